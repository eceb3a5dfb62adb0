#!/usr/bin/env bash
# The window's screenshots in assets/screenshots/ and assets/screenshot.png (issue 10).
# Usage: scripts/gui-screenshots.sh [BINARY]   (default ./target/release/handoff)
# Needs /work/shared/tools/gui-shot (Xvfb, xdotool, imagemagick). The click positions are the
# plots' time axis at each size: 7.0 s, 7.4 s and 8.5 s of the compare demo's 10 s window at its
# end (4-14 s); the B_0 X field of the tuning panel.
set -eu
B=${1:-./target/release/handoff}
S=${GUI_SHOT:-/work/shared/tools/gui-shot}
T=$(mktemp -d)
D=assets/screenshots
shot() { # size, demo, out, acts...
  local size=$1 demo=$2 out=$3; shift 3
  local w=${size%x*} h=${size#*x}
  local acts=(--act "search --name Handoff windowsize %@ $w $h")
  for a in "$@"; do acts+=(--act "$a"); done
  HANDOFF_DEMO=$demo "$S" --size "$size" --wait 4 "${acts[@]}" --out "$T/$out.png" -- "$B"
}
small() { convert "$1" -colors 256 "PNG8:$2"; }
# The compare demo (Exp2: proposed/paper, proposed/extended and vac) at its end (shot -2),
# then paused: time cursor at 7.4 s, Ctrl+click A at 7.0 s, Shift+click B at 8.5 s, pointer off
# the plots (shot -6).
for spec in "1920x1080 768 725 886 300" "1280x720 553 536 599 220"; do
  read -r size scrub a b y <<<"$spec"
  shot "$size" compare "compare-$size" "mousemove 5 5 sleep 20" \
    "mousemove $scrub $y click 1" \
    "mousemove $a $y sleep 0.3 keydown ctrl sleep 0.3 click 1 sleep 0.3 keyup ctrl" \
    "mousemove $b $y sleep 0.3 keydown shift sleep 0.3 click 1 sleep 0.3 keyup shift" \
    "mousemove 5 5"
  small "$T/compare-$size-2.png" "$D/compare-demo-$size.png"
  small "$T/compare-$size-6.png" "$D/paused-scrub-cursors-$size.png"
  shot "$size" compare "help-$size" "mousemove 5 5 sleep 8 key F1"
  small "$T/help-$size-2.png" "$D/help-$size.png"
done
# A refused edit: B_0 X = 10 N·s/m is below B_min X = 18 N·s/m.
for spec in "1920x1080 188 360" "1280x720 188 360"; do
  read -r size x y <<<"$spec"
  shot "$size" interactive "refused-$size" "mousemove $x $y click 1 sleep 0.5 key ctrl+a type 10" "key Return mousemove 5 5"
  small "$T/refused-$size-3.png" "$D/refused-edit-$size.png"
done
cp "$D/compare-demo-1920x1080.png" assets/screenshot.png
rm -rf "$T"
