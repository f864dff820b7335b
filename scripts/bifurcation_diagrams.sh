#!/usr/bin/env bash
# Bifurcation diagrams of the studies' findings pages (studies/*/findings.md) from the branch files in
# results/ (the options files in options/ make them; each file's header gives its command, e.g.
# options/study3_periodic_kappa0_0.opts),
# and the table of every located bifurcation (OUTDIR/bifurcations.md). Not drawn here: study3_steady_all,
# study5_steady_all, study3_kappa0_pi4 and study5_beta_1.2 (made from other runs).
#   scripts/bifurcation_diagrams.sh [OUTDIR]     (default results; FILA, PYTHON: the commands)
# It never writes over a file git tracks (the copies in docs/diagrams/): such an output is refused and
# counts as failed.
# Every output is written to a temporary file in OUTDIR and renamed only when complete, so a failure
# leaves the previous file as it was. A diagram whose files are not all there is skipped and says which
# are missing; the table is made of the files that are there (and says which are not), and skipped if
# none is. Status 1 if any diagram or the table failed (after trying all of them), else 0.
set -uo pipefail
out=${1:-results}
fila=${FILA:-fila}
python=${PYTHON:-python3}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
r=results
mkdir -p "$out" || { echo "cannot make $out" >&2; exit 1; }
failed=()
tmp=
trap 'rm -f "$tmp"' EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

tracked() {                                # tracked PATH: is PATH a file git tracks?
  [[ -d $(dirname "$1") ]] || return 1
  git -C "$(dirname "$1")" ls-files --error-unmatch -- "$(basename "$1")" >/dev/null 2>&1
}

plot() {                                   # plot NAME FILE=LABEL ...
  local name=$1; shift
  local missing=() item
  for item in "$@"; do [[ -e ${item%%=*} ]] || missing+=("${item%%=*}"); done
  if ((${#missing[@]})); then echo "skipped $name: missing ${missing[*]}"; return 0; fi
  if tracked "$out/$name.png"; then
    echo "refused $name: $out/$name.png is a tracked file; give another OUTDIR" >&2
    failed+=("$name"); return 0
  fi
  tmp="$out/.$name.tmp.png"                # fila plot takes the format from the extension
  if $fila plot bifurcation "$@" -o "$tmp" >/dev/null && [[ -s $tmp ]] && mv -f "$tmp" "$out/$name.png"; then
    echo "wrote $out/$name.png"
  else
    rm -f "$tmp"
    echo "FAILED $name: $out/$name.png left as it was" >&2
    failed+=("$name")
  fi
}

# the worked example of README.md and docs/cli.md (options/study3_periodic_kappa0_0.opts; -cont_hopf_mode rotating: whirling)
plot study3_kappa0_0 $r/study3_steady_k000.h5=steady $r/study3_periodic_k0.h5="planar beating" \
  $r/study3_whirling_k0.h5=whirling
plot study3_kappa0_pi2 $r/study3_steady_k002.h5=steady $r/study3_periodic_k2.h5=P1 \
  $r/study3_whirling_k2.h5="tilted whirling"
plot study3_kappa0_3pi4 $r/study3_steady_k003.h5=steady $r/study3_periodic_k3.h5=P1 \
  $r/study3_inplane_k3.h5="asymmetric in-plane beating (3D)"
plot study1_kappa0_3pi4_planar $r/study1_steady_k003.h5="steady (planar model)" \
  $r/study1_beating_k3.h5="asymmetric beating (planar model)"
plot study3_whirling_in_kappa0 $r/study3_whirling_f40_kappa0.h5="tilted whirling, f = 40" \
  $r/study3_whirling_f50_kappa0.h5="tilted whirling, f = 50" $r/study3_whirling_f70_kappa0.h5="tilted whirling, f = 70"
for b in 1.3 1.4; do
  k=$([[ $b == 1.3 ]] && echo 001 || echo 002)
  extra=()
  [[ $b == 1.3 ]] && extra=($r/study5_bp_b1.3.h5="elliptical whirling")
  plot study5_beta_$b $r/study5_steady_k$k.h5=steady $r/study5_inplane_b$b.h5="in-plane beating" \
    $r/study5_offplane_b$b.h5="off-plane beating" "${extra[@]}"
done
plot study6_beta_2 $r/study6_steady_b2.h5=steady $r/study6_inplane_b2.h5="asymmetric in-plane beating" \
  $r/study6_offplane_b2.h5="off-plane beating"

# the table: the branch files the options files name, in this order
expected=($r/study3_steady_k00{0,1,2,3}.h5 $r/study5_steady_k00{0,1,2}.h5 $r/study3_periodic_k{0,1,2,3}.h5
          $r/study3_whirling_k{0,1,2}.h5 $r/study3_inplane_k3.h5 $r/study1_beating_k3.h5
          $r/study3_whirling_f{40,50,70}_kappa0.h5 $r/study5_bp_b1.{2,3}.h5 $r/study5_{inplane,offplane}_b1.{2,3,4}.h5
          $r/study6_{inplane,offplane,steady}_b2.h5)
files=() missing=()
for f in "${expected[@]}"; do if [[ -e $f ]]; then files+=("$f"); else missing+=("$f"); fi; done
if ((${#missing[@]})); then echo "bifurcations.md: missing ${missing[*]}"; fi
if ((${#files[@]} == 0)); then
  echo "skipped bifurcations.md: none of its branch files is there; $out/bifurcations.md left as it was"
elif tracked "$out/bifurcations.md"; then
  echo "refused bifurcations.md: $out/bifurcations.md is a tracked file; give another OUTDIR" >&2
  failed+=(bifurcations.md)
else
  tmp="$out/.bifurcations.md.tmp"
  if $python "$here/bifurcation_table.py" "${files[@]}" > "$tmp" && mv -f "$tmp" "$out/bifurcations.md"; then
    echo "wrote $out/bifurcations.md (${#files[@]} branch files${missing:+, ${#missing[@]} missing})"
  else
    rm -f "$tmp"
    echo "FAILED bifurcations.md: $out/bifurcations.md left as it was" >&2
    failed+=(bifurcations.md)
  fi
fi
if ((${#failed[@]})); then echo "failed: ${failed[*]}" >&2; exit 1; fi
exit 0
