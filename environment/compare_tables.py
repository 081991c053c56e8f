"""Compare regenerated atlas tables (untracked) with the committed ones (tracked), cell by cell.

Run after `make atlas-cache`, before committing: .venv/bin/python environment/compare_tables.py

Pairs are matched by worker + task hash (+ parameters other than 'code', and a problem
builder's options without its 'source', the hash of the builder's code)."""
import json, subprocess, sys
from pathlib import Path
import pandas as pd
import numpy as np
d = Path(sys.argv[1] if len(sys.argv) > 1 else "notebooks/atlas_cache")
tracked = set(subprocess.run(["git", "ls-files", str(d)], capture_output=True, text=True).stdout.split())
def key(j):
    params = {k: v for k, v in j["parameters"].items() if k != "code"}
    if isinstance(params.get("problem"), dict):       # the builder's code, like 'code'
        params["problem"] = {k: v for k, v in params["problem"].items() if k != "source"}
    return (j["worker"], j["tasks"], json.dumps(params, sort_keys=True))
old, new = {}, {}
for js in sorted(d.glob("*.json")):
    j = json.loads(js.read_text())
    (old if str(js) in tracked else new).setdefault(key(j), []).append(js)
ok = True
for k, paths in new.items():
    for p in paths:
        if k not in old:
            print(f"NEW (no committed counterpart): {p.name} ({k[0]})"); continue
        o = old[k][0]
        a = pd.read_csv(o.with_suffix(".csv"), keep_default_na=False)
        b = pd.read_csv(p.with_suffix(".csv"), keep_default_na=False)
        diffs = []
        if list(a.columns) != list(b.columns) or len(a) != len(b):
            diffs.append(f"shape/columns differ {a.shape} {b.shape}")
        else:
            for c in a.columns:
                x, y = a[c].astype(str).to_numpy(), b[c].astype(str).to_numpy()
                n = int((x != y).sum())
                if n:
                    diffs.append(f"{c}: {n} cells")
        print(f"{'EQUAL' if not diffs else 'DIFF '} {o.name} -> {p.name} ({k[0]})" + ("" if not diffs else ": " + "; ".join(diffs)))
        ok &= not diffs
stale = [ps[0].name for k, ps in old.items() if k not in new]
print("committed tables with no regenerated counterpart:", stale)
