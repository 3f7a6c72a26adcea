/* SPDX-License-Identifier: MIT */
/* Replays fuzz inputs (files named on the command line) through the fuzz
 * target without libFuzzer, so crashers found once stay regression tests in
 * every build, sanitized or not. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void usage(FILE *f)
{
    fprintf(f, "usage: fuzz_replay FILE...   (e.g. fuzz/corpus/*)\n"
               "  replays each FILE through the fuzz target (fuzz/fuzz_api.c); no flags\n"
               "  --help, -h  this text\n");
}

int main(int argc, char **argv)
{
    int replayed = 0;
    for (int i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        }
        if (argv[i][0] == '-') { /* a flag: this program takes none */
            fprintf(stderr, "fuzz_replay: unknown flag %s\n", argv[i]);
            usage(stderr);
            return 2;
        }
    }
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
