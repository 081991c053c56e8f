#!/usr/bin/env bash
# `make check-portability`: run the nbval suite under conditions that move the last
# bits of floating-point results, so that the stored outputs are shown to hold on
# other machines: one and two BLAS threads, and other OpenBLAS kernels than the one
# this CPU picks.  Each condition is checked first with threadpoolctl (an OpenBLAS
# that ignores OPENBLAS_CORETYPE would make a condition a no-op: it is then an error).
# Usage: environment/check_portability.sh [NOTEBOOK.ipynb ...]  (default: all);
# ONLY=PATTERN runs the conditions whose label contains PATTERN (ONLY=NumPy, ONLY=kernel).
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
py=.venv/bin/python
notebooks=("$@")
[ ${#notebooks[@]} -gt 0 ] || notebooks=(notebooks/*.ipynb)
# conditions: "label|environment"; kernels this x86-64 CPU can run, older than its own;
# and NumPy's own loops without their AVX-512 versions (X86_V4 and the groups above it in
# NumPy 2.4 and later), whose float64 log, exp, ... differ from the C library's in the last bit
# (np.log for about 1 argument in 10^4): the loops of a machine without AVX-512
conditions=(
  "1 BLAS thread|OPENBLAS_NUM_THREADS=1"
  "2 BLAS threads|OPENBLAS_NUM_THREADS=2"
  "kernel Haswell|OPENBLAS_CORETYPE=Haswell"
  "kernel Sandybridge|OPENBLAS_CORETYPE=Sandybridge"
  "kernel Nehalem|OPENBLAS_CORETYPE=Nehalem"
  "kernel Prescott|OPENBLAS_CORETYPE=Prescott"
  "NumPy without AVX-512|NPY_DISABLE_CPU_FEATURES=X86_V4,AVX512_ICL,AVX512_SPR"
)
[ "$(uname -m)" = x86_64 ] || conditions=("${conditions[@]:0:2}")
summary=() failed=0
mkdir -p book/_build
for cond in "${conditions[@]}"; do
  label=${cond%%|*} envs=${cond#*|}
  [[ -z ${ONLY:-} || $label == *"$ONLY"* ]] || continue
  blas=$(env $envs $py -c "
import numpy, scipy.linalg, threadpoolctl
print(sorted({(i['architecture'], i['num_threads']) for i in threadpoolctl.threadpool_info() if i['user_api'] == 'blas'}))")
  echo "== $label ($envs): BLAS (kernel, threads) = $blas"
  case $envs in
    NPY_DISABLE_CPU_FEATURES=*)
      # NumPy >= 2.4 names the AVX-512 level X86_V4; an older NumPy (or a failed
      # query) is "NOT APPLIED", never "not needed"
      on="from numpy._core._multiarray_umath import __cpu_features__ as f
assert 'X86_V4' in f, 'this NumPy has no X86_V4 group (NumPy >= 2.4 has)'
print(' '.join(g for g in ('X86_V4', 'AVX512_ICL', 'AVX512_SPR') if f.get(g)) or 'none')"
      if ! here=$($py -c "$on" 2>&1) || ! simd=$(env $envs $py -c "$on" 2>&1); then
        echo "   NumPy's CPU features could not be read: ${here:-} ${simd:-}"; failed=1
        summary+=("$label: NOT APPLIED (NumPy's CPU features unreadable)"); continue
      fi
      echo "   NumPy's AVX-512 groups on: $here; with the condition: $simd"
      if [[ $here != *X86_V4* ]]; then
        echo "   this CPU has no AVX-512: NumPy already runs the other loops; condition not needed"
        summary+=("$label: not needed (no AVX-512 here)"); continue
      fi
      if [ "$simd" != none ]; then
        echo "   NumPy did not turn X86_V4 off: condition not checked"; failed=1
        summary+=("$label: NOT APPLIED ($simd)"); continue
      fi ;;
    OPENBLAS_CORETYPE=*) want=${envs#OPENBLAS_CORETYPE=}
      [ "$want" = Prescott ] && want=Katmai   # OpenBLAS names its Prescott kernel Katmai
      if [[ $blas != *"'$want'"* ]]; then
        echo "   OpenBLAS did not switch to $want: condition not checked"; failed=1
        summary+=("$label: NOT APPLIED ($blas)"); continue
      fi ;;
  esac
  t0=$SECONDS
  if env $envs make --no-print-directory nbval NB="${notebooks[*]}" \
       NBVAL_CACHE= JOBS=2 > "book/_build/portability-${label// /_}.log" 2>&1; then
    summary+=("$label: passed ($((SECONDS - t0)) s)")
  else
    failed=1
    summary+=("$label: FAILED ($((SECONDS - t0)) s), see book/_build/portability-${label// /_}.log")
    grep -E "^(FAILED|notebooks/.*make notebooks)" "book/_build/portability-${label// /_}.log" | sed 's/^/   /'
  fi
done
if [ ${#summary[@]} -eq 0 ]; then
  echo "check-portability: ONLY=${ONLY:-} names no condition (labels: $(printf '%s; ' "${conditions[@]%%|*}"))"
  exit 2
fi
echo "check-portability: nbval on ${#notebooks[@]} notebooks"
printf '  %s\n' "${summary[@]}"
exit $failed
