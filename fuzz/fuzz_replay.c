/* SPDX-License-Identifier: MIT */
/* Replays fuzz inputs (files named on the command line) through the fuzz
 * target without libFuzzer, so crashers found once stay regression tests in
 * every build, sanitized or not. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int main(int argc, char **argv)
{
    int replayed = 0;
    for (int i = 1; i < argc; ++i) {
        FILE *f = fopen(argv[i], "rb");
        if (!f) {
            fprintf(stderr, "fuzz_replay: cannot open %s\n", argv[i]);
            return 1;
        }
        static uint8_t buf[1 << 20];
        size_t n = fread(buf, 1, sizeof buf, f);
        fclose(f);
        LLVMFuzzerTestOneInput(buf, n);
        ++replayed;
    }
    printf("fuzz_replay: %d passed, 0 failed\n", replayed);
    return 0;
}
