#!/usr/bin/env bash
# Study 9: animations of tilted whirling (pi/2, 1, 45), P1 (3pi/4, 1, 200), elliptical whirling
# (0, 1.2, 46) and asymmetric beating (3pi/4, 2, 40): an IVP from the perturbed upright state each,
# then `fila plot animation` (MP4, H.264) and `fila plot trajectory` (snapshots).
#   scripts/study9_animations.sh [OUTDIR]    (default results/study9)
# FILA: the fila command (default: .venv/bin/fila of this checkout, else fila on PATH). The movies are
# MP4, so ffmpeg is required (scripts/bootstrap.sh installs it with apt-get where it may). What was run
# (commit, commands, times, each movie's codec, frames, duration and size) goes to OUTDIR/record.txt.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
out=${1:-results/study9}
if [ -n "${FILA:-}" ]; then fila=$FILA
elif [ -x "$root/.venv/bin/fila" ]; then fila=$root/.venv/bin/fila
else fila=fila
fi
# fila plot animation would fall back to a GIF: these movies are meant as MP4
if ! command -v ffmpeg >/dev/null 2>&1 || ! command -v ffprobe >/dev/null 2>&1; then
  echo "study9_animations.sh: the movies are MP4 and need ffmpeg and ffprobe (apt-get install ffmpeg)" >&2
  exit 1
fi
mkdir -p "$out"
record=$out/record.txt
{
  echo "scripts/study9_animations.sh $out: $(date -u '+%Y-%m-%d %H:%M UTC'), commit" \
       "$(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo unknown)$(git -C "$root" diff --quiet HEAD -- fila_petsc 2>/dev/null || echo ' (fila_petsc modified)')," \
       "$(nproc) cores, load $(cut -d ' ' -f 1-3 /proc/loadavg); $(ffmpeg -version | head -n 1 | cut -d ' ' -f 1-3)"
} > "$record"
while read -r name kappa0 beta f; do
  t0=$SECONDS
  ivp=("$fila" ivp -fil_kappa0 "$kappa0" -fil_beta "$beta" -fil_f "$f" -ivp_t_final 20 -ivp_output_dt 0.002
       -o "$out/$name.h5" -summary "$out/$name.json" -quiet)
  "${ivp[@]}"
  t1=$SECONDS
  "$fila" plot animation "$out/$name.h5" -o "$out/$name.mp4"
  "$fila" plot trajectory "$out/$name.h5" -o "$out/$name.png"
  probe=$(ffprobe -v error -select_streams v:0 -count_frames -show_entries \
          stream=codec_name,pix_fmt,width,height,nb_read_frames:format=duration -of default=nw=1 "$out/$name.mp4" | tr '\n' ' ')
  {
    echo "$name: ${ivp[*]#"$root/"}"
    echo "  ivp $((t1 - t0)) s, plots $((SECONDS - t1)) s; $name.mp4: $(stat -c %s "$out/$name.mp4") bytes, $probe"
  } >> "$record"
done <<'LIST'
tilted_whirling 1.5707963267948966 1 45
P1 2.356194490192345 1 200
elliptical_whirling 0 1.2 46
asymmetric_beating 2.356194490192345 2 40
LIST
cat "$record"
