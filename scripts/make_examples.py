"""Write examples/: partial label maps of held-out houses with their true maps, for users to try.

    .venv/bin/python scripts/make_examples.py runs/data-h60

The pairs come from the val split of a `plmd collect --scenes 60 --seed 0 --augment 2` dataset,
whose val houses the shipped model never trained on. Each example is the input (white = unknown)
and the scene's true layout, cropped the same way; examples/README.md lists their scale.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from plmd_cli.data.store import open_dataset

PAIRS = ["h0000_e00_t0150_a0", "h0011_e00_t0200_a0", "h0020_e00_t0125_a0", "h0038_e00_t0125_a0"]


def main(data: str, out: str = "examples") -> None:
    ds = open_dataset(data, verify=True)
    by_id = {r["id"]: r for r in ds.split("val")}
    out_dir = Path(out)
    out_dir.mkdir(exist_ok=True)
    rows, stems = [], []
    for pid in PAIRS:
        rec = by_id[pid]
        stem = f"{rec['scene']}_step{rec['step']:03d}"
        stems.append(stem)
        shutil.copyfile(ds.root / rec["input"], out_dir / f"{stem}_partial.png")
        shutil.copyfile(ds.root / rec["truth"], out_dir / f"{stem}_truth.png")
        rows.append(f"| `{stem}_partial.png` | `{stem}_truth.png` | {rec['observed_fraction']:.0%} | "
                    f"{rec['metres_per_pixel']:.4f} |")
    (out_dir / "README.md").write_text(
        "# Examples: partial label maps of held-out houses\n\n"
        "Each `*_partial.png` is what the explorer had mapped after the given number of steps (white = unknown),\n"
        "`*_truth.png` the house's true layout in the same frame. The houses are in the val split of the\n"
        "training data, so the shipped model never saw them. Try:\n\n"
        "```bash\n"
        f"plmd complete examples/{stems[0]}_partial.png --out pred.png\n"
        f"plmd localize pred.png --goal bed --overlay bed.png --metres-per-pixel "
        f"{by_id[PAIRS[0]]['metres_per_pixel']:.4f}\n"
        "```\n\n"
        "| partial map | true map | observed (share of the house) | metres per pixel |\n|---|---|---|---|\n"
        + "\n".join(rows) + "\n\nMade by `python scripts/make_examples.py runs/data-h60` (palette `plmd`).\n")


if __name__ == "__main__":
    main(*sys.argv[1:])
