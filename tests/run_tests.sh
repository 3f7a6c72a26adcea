#!/bin/sh
# SPDX-License-Identifier: MIT
# Runs test jobs a few at a time (the programs are single-threaded and
# independent, so two cores halve the wall time). Quiet: one line per job as
# it ends, `[k/N] label (s)` with an estimate of the time left, each job's
# full output in LOG_DIR/<label>.log, printed only for the jobs that failed,
# and one summary line at the end: `N passed, N failed`. Exits 1 if any failed.
# Usage: tests/run_tests.sh LOG_DIR JOBS < job_list
# Each line of job_list: a label without spaces, a space, a shell command.
set -u
dir=$1
jobs=$2
mkdir -p "$dir"
rm -f "$dir"/job_* "$dir"/*.log "$dir"/done
list="$dir/job_list"
cat >"$list"
n=$(wc -l <"$list" | tr -d ' ')
[ "$n" -gt 0 ] || {
    echo "0 passed, 0 failed"
    exit 0
}
start=$(date +%s)
# Each job: its output to job_K.log, exit status to job_K.rc, seconds to
# job_K.time. The progress line is written under a lock (flock where there
# is one) so that k counts the jobs ended so far.
seq 1 "$n" | xargs -P "$jobs" -I{} sh -c '
    line=$(sed -n "$1p" "$2")
    label=${line%% *}
    t0=$(date +%s)
    sh -c "${line#* }" >"$3/job_$1.log" 2>&1
    rc=$?
    echo $rc >"$3/job_$1.rc"
    t=$(($(date +%s) - t0))
    echo $t >"$3/job_$1.time"
    progress() {
        echo "$label" >>"$3/done"
        k=$(wc -l <"$3/done" | tr -d " ")
        el=$(($(date +%s) - $5))
        eta=""
        [ "$k" -lt "$4" ] && eta=", about $((el * ($4 - k) / k)) s left"
        st=""
        [ "$rc" != 0 ] && st=" FAILED (exit $rc)"
        echo "[$k/$4] $label ($t s)$st$eta"
    }
    if command -v flock >/dev/null 2>&1; then
        exec 9>>"$3/lock"
        flock 9
    fi
    progress "$@"
' _ {} "$list" "$dir" "$n" "$start"
pass=0
fail=0
i=1
while [ "$i" -le "$n" ]; do
    line=$(sed -n "${i}p" "$list")
    label=${line%% *}
    # the label names the log (slashes made dashes)
    log="$dir/$(echo "$label" | tr '/' '-').log"
    mv "$dir/job_$i.log" "$log" 2>/dev/null
    rc=$(cat "$dir/job_$i.rc" 2>/dev/null || echo "none")
    if [ "$rc" = 0 ]; then
        pass=$((pass + 1))
    else
        fail=$((fail + 1))
        echo "== $label FAILED (exit $rc, $(cat "$dir/job_$i.time" 2>/dev/null || echo '?') s): $log"
        echo "   command: ${line#* }"
        cat "$log" 2>/dev/null
        echo "== end of $label"
    fi
    i=$((i + 1))
done
rm -f "$dir"/job_*.rc "$dir"/job_*.time "$dir/lock"
echo "logs: $dir ($(($(date +%s) - start)) s)"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
