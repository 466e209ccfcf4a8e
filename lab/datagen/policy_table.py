#!/usr/bin/env python3
"""Markdown table of the committed policy files (their metadata) for data/README.md.

    .venv-datagen/bin/python lab/datagen/policy_table.py data/policies/*.safetensors
"""

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from policy_np import read_safetensors  # noqa: E402

ORDER = {"random": 0, "medium": 1, "expert": 2}


def main(paths):
    rows = []
    for p in paths:
        _, m = read_safetensors(p)
        ev = json.loads(m.get("eval") or "{}")
        chk = json.loads(m.get("export_check_max_abs_diff") or "{}")
        rows.append(((m["env"], ORDER[m["level"]]),
                     f"| `{os.path.basename(p)}` | {m['algo'].upper()} {json.loads(m['net'])} | "
                     f"{int(m['step']):,} | {ev.get('return_mean', float('nan')):.1f} ± "
                     f"{ev.get('return_std', float('nan')):.1f} | {ev.get('normalised', float('nan')):.1f} | "
                     f"{ev.get('len_mean', float('nan')):.0f} | {ev.get('rootx_gain_mean', float('nan')):.2f} | "
                     f"{max(chk.get('action', 0), chk.get('mean', 0), chk.get('std', 0)):.1e} |"))
    print("| policy file | algo, net | step | return (10 eps, mean ± std) | normalised | "
          "mean len | rootx gain m | export check (max abs diff) |")
    print("|---|---|---|---|---|---|---|---|")
    print("\n".join(r for _, r in sorted(rows)))


if __name__ == "__main__":
    main(sys.argv[1:])
