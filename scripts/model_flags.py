#!/usr/bin/env python3
"""Print a checkpoint's resolution and the `plmd train` flags that build its networks:
"RES --variant ... --arch ... --head ...". A fine-tune (`plmd train --init-from C`) must build the
same networks as C and collect at its resolution; scripts/own_maps.sh and scripts/train_broad.sh
read both from here.  Usage: scripts/model_flags.py CHECKPOINT/config.json"""

import json
import sys

if len(sys.argv) != 2:
    sys.exit("usage: scripts/model_flags.py CHECKPOINT/config.json")
try:
    m = json.load(open(sys.argv[1]))["model"]
except (OSError, ValueError, KeyError) as e:
    sys.exit(f"model_flags.py: {sys.argv[1]} is not a checkpoint's config.json ({type(e).__name__}: {e})")
flags = [f"--variant {m['variant']}", f"--arch {m['arch']}", f"--head {m['head']}", f"--fusion {m['fusion']}",
         f"--T {m['T']}", f"--schedule {m['schedule']}", f"--prediction {m['prediction']}",
         f"--default-steps {m['default_steps']}", f"--val-steps {m['default_steps'] or m['T']}"]
if m.get("self_condition"):
    flags.append("--self-condition")
print(m["resolution"], " ".join(flags))
