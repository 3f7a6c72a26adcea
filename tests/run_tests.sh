#!/bin/sh
# SPDX-License-Identifier: MIT
# Runs make test's jobs a few at a time (the programs are single-threaded and
# independent, so two cores halve the wall time), then prints every job's
# output in the order given, with its time, and fails if any job failed.
# Usage: tests/run_tests.sh LOG_DIR JOBS < job_list
# Each line of job_list: a label without spaces, a space, a shell command.
set -u
dir=$1
jobs=$2
mkdir -p "$dir"
rm -f "$dir"/job_*
list="$dir/job_list"
cat >"$list"
n=$(wc -l <"$list" | tr -d ' ')
[ "$n" -gt 0 ] || exit 0
# Each job: its output to job_K.log, its exit status to job_K.rc, its
# seconds to job_K.time; a line on stderr as it ends, so a long run shows
# progress.
seq 1 "$n" | xargs -P "$jobs" -I{} sh -c '
    line=$(sed -n "$1p" "$2")
    label=${line%% *}
    t0=$(date +%s)
    sh -c "${line#* }" >"$3/job_$1.log" 2>&1
    echo $? >"$3/job_$1.rc"
    echo $(($(date +%s) - t0)) >"$3/job_$1.time"
    echo "   finished $label ($(cat "$3/job_$1.time") s, exit $(cat "$3/job_$1.rc"))" >&2
' _ {} "$list" "$dir"
fail=0
i=1
while [ "$i" -le "$n" ]; do
    line=$(sed -n "${i}p" "$list")
    label=${line%% *}
    rc=$(cat "$dir/job_$i.rc" 2>/dev/null || echo "none")
    echo "== $label ($(cat "$dir/job_$i.time" 2>/dev/null || echo '?') s)"
    cat "$dir/job_$i.log" 2>/dev/null
    if [ "$rc" != 0 ]; then
        echo "== $label: FAILED (exit $rc)"
        fail=1
    fi
    i=$((i + 1))
done
exit "$fail"
