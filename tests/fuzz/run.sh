#!/usr/bin/env bash
# Fuzz every FMU of the loop for SECONDS each, as an FMI 2.0 FMU with tests/fuzz/fmi_fuzz.c and as an FMI 3.0
# one with tests/fuzz/fmi3_fuzz.c, under AddressSanitizer and UndefinedBehaviorSanitizer (the harness and the
# FMU's binary, compiled by clang with libFuzzer's coverage).
#
#   bash tests/fuzz/run.sh SECONDS
#
# Needs clang and libFuzzer (Debian: clang-14 libfuzzer-14-dev) and the project installed. The seed corpus is
# tests/fuzz/corpus/ (copied: the run does not change it). Exits non-zero on any finding: a crash, a hang (over
# 1 s for one input), a sanitizer report or an fmi2Fatal/fmi3Fatal; the inputs that found them are kept in
# $FUZZ_FINDINGS (default: ./fuzz-findings/). The last line is "fuzz: N executions, K findings".
set -euo pipefail
seconds="${1:?usage: bash tests/fuzz/run.sh SECONDS}"
here="$(cd "$(dirname "$0")" && pwd)"
clang="$(command -v clang || command -v clang-14 || true)"
[ -n "$clang" ] || { echo "fuzz: clang not found (Debian: apt-get install clang-14 libfuzzer-14-dev)" >&2; exit 2; }
python="${PYTHON:-python3}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
findings_dir="${FUZZ_FINDINGS:-$PWD/fuzz-findings}"
sanitize="-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g"

headers="$("$python" -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))")"
executions=0
findings=0
for version in 2 3; do
    harness="$( [ "$version" = 2 ] && echo fmi_fuzz || echo fmi3_fuzz )"
    SUPERCAV_SHIM_CC="$clang" SUPERCAV_SHIM_CFLAGS="-Wno-unknown-warning-option -fsanitize=fuzzer-no-link ${sanitize}" \
        "$python" -c "import sys; from supercav_cosim.loop.fmus import build_fmus; build_fmus(sys.argv[1], fmi_version=$version)" \
        "$work/fmi$version"
    "$clang" -O1 -fsanitize=fuzzer ${sanitize} -I"$headers" "$here/$harness.c" -o "$work/$harness" -ldl
    for fmu in "$work/fmi$version"/*.fmu; do
        model="$(basename "$fmu" .fmu)"
        name="$model (FMI $version)"
        run="$work/fmi$version-$model"
        mkdir -p "$run/fmu" "$run/corpus"
        "$python" -c "import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])" "$fmu" "$run/fmu"
        guid="$("$python" -c "import sys; from fmpy import read_model_description as r; print(r(sys.argv[1]).guid)" "$fmu")"
        cp "$here"/corpus/* "$run/corpus/"
        status=0
        FUZZ_FMU_DIR="$run/fmu" FUZZ_MODEL="$model" FUZZ_GUID="$guid" \
            "$work/$harness" -max_total_time="$seconds" -timeout=1 -rss_limit_mb=4096 -print_final_stats=1 \
            -artifact_prefix="$run/finding-" "$run/corpus" > "$run/log" 2>&1 || status=$?
        runs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$run/log" | tail -1)"
        executions=$((executions + ${runs:-0}))
        if [ "$status" -ne 0 ]; then
            findings=$((findings + 1))
            mkdir -p "$findings_dir"
            cp "$run"/finding-* "$findings_dir/" 2>/dev/null || true
            cp "$run/log" "$findings_dir/fmi$version-$model.log"
            echo "fuzz: $name: finding (exit $status); its log and input are in $findings_dir" >&2
            grep -E "ERROR|runtime error|Fatal|SUMMARY|timeout" "$run/log" | head -5 >&2 || true
        else
            echo "fuzz: $name: ${runs:-0} executions, no finding" >&2
        fi
    done
done
echo "fuzz: $executions executions, $findings findings"
[ "$findings" -eq 0 ]
