#!/usr/bin/env bash
# Fuzz every FMU of the loop with tests/fuzz/fmi_fuzz.c for SECONDS each, under AddressSanitizer and
# UndefinedBehaviorSanitizer (the harness and the FMU's shim, compiled by clang with libFuzzer's coverage).
#
#   bash tests/fuzz/run.sh SECONDS
#
# Needs clang and libFuzzer (Debian: clang-14 libfuzzer-14-dev) and the project installed. The seed corpus is
# tests/fuzz/corpus/ (copied: the run does not change it). Exits non-zero on any finding: a crash, a hang (over
# 1 s for one input), a sanitizer report or an fmi2Fatal; the inputs that found them are kept in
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

SUPERCAV_SHIM_CC="$clang" SUPERCAV_SHIM_CFLAGS="-Wno-unknown-warning-option -fsanitize=fuzzer-no-link ${sanitize}" \
    "$python" -c "import sys; from supercav_cosim.fmus import build_fmus; build_fmus(sys.argv[1])" "$work/fmus"
headers="$("$python" -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))")"
"$clang" -O1 -fsanitize=fuzzer ${sanitize} -I"$headers" "$here/fmi_fuzz.c" -o "$work/fmi_fuzz" -ldl

executions=0
findings=0
for fmu in "$work"/fmus/*.fmu; do
    model="$(basename "$fmu" .fmu)"
    mkdir -p "$work/$model/fmu" "$work/$model/corpus"
    "$python" -c "import sys, zipfile; zipfile.ZipFile(sys.argv[1]).extractall(sys.argv[2])" "$fmu" "$work/$model/fmu"
    guid="$("$python" -c "import sys; from fmpy import read_model_description as r; print(r(sys.argv[1]).guid)" "$fmu")"
    cp "$here"/corpus/* "$work/$model/corpus/"
    status=0
    FUZZ_FMU_DIR="$work/$model/fmu" FUZZ_MODEL="$model" FUZZ_GUID="$guid" \
        "$work/fmi_fuzz" -max_total_time="$seconds" -timeout=1 -rss_limit_mb=4096 -print_final_stats=1 \
        -artifact_prefix="$work/$model/finding-" "$work/$model/corpus" > "$work/$model/log" 2>&1 || status=$?
    runs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$work/$model/log" | tail -1)"
    executions=$((executions + ${runs:-0}))
    if [ "$status" -ne 0 ]; then
        findings=$((findings + 1))
        mkdir -p "$findings_dir"
        cp "$work/$model"/finding-* "$findings_dir/" 2>/dev/null || true
        cp "$work/$model/log" "$findings_dir/$model.log"
        echo "fuzz: $model: finding (exit $status); its log and input are in $findings_dir" >&2
        grep -E "ERROR|runtime error|fmi2Fatal|SUMMARY|timeout" "$work/$model/log" | head -5 >&2 || true
    else
        echo "fuzz: $model: ${runs:-0} executions, no finding" >&2
    fi
done
echo "fuzz: $executions executions, $findings findings"
[ "$findings" -eq 0 ]
