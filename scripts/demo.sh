#!/usr/bin/env bash
# The main job on the embedded default, end to end. `make demo` runs this inside .venv.
set -euo pipefail
OUT=${PLMD_DEMO_OUT:-runs/demo}
mkdir -p "$OUT"
echo "== palettes" >&2
plmd palette list
plmd palette show plmd --out "$OUT/legend_plmd.png" >/dev/null
echo "== label map conversions (tensor -> PNG -> SemExp palette -> tensor)" >&2
python - "$OUT" <<'PY'
import sys
import numpy as np
from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN, labels_to_tensor, load_palette, write_map_tensor
out = sys.argv[1]
p = load_palette("plmd")
labels = np.full((64, 96), FREE, np.int16)
labels[[0, -1], :] = OBSTACLE; labels[:, [0, -1, 48]] = OBSTACLE; labels[20:30, 48] = FREE
labels[10:18, 10:22] = CATEGORY_BASE + p.category_index("bed")
labels[40:46, 60:80] = CATEGORY_BASE + p.category_index("couch")
labels[:, 70:] = UNKNOWN
write_map_tensor(f"{out}/example_map.npz", labels_to_tensor(labels, p.n))
PY
plmd maps convert "$OUT/example_map.npz" "$OUT/example_map.png"
plmd maps convert "$OUT/example_map.png" "$OUT/example_map_semexp.png" --to-palette semexp
plmd maps info "$OUT/example_map_semexp.png" --palette semexp
echo "demo outputs in $OUT" >&2
