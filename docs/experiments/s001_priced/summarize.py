"""Summarise an s001 run folder: per method, evaluation outcomes, hovering trials and training episodes.

Usage: python summarize.py RUN_DIR (a folder with runs/pin_header/<method>/seed<k>/).
"""
import json, csv, sys, collections, statistics as st
from pathlib import Path
root = Path(sys.argv[1]) / "runs" / "pin_header"
for kind in ("gmr_alone", "naf_gmr", "ddpg_gmr", "naf_no_initial"):
    ends = collections.Counter(); ins = n = 0; hover = 0; fm = []
    tr_last = []; tr_succ_eps = []; tr_fail_eps = []
    for sd in sorted((root / kind).glob("seed*")):
        f = sd / ("eval_final.json" if kind != "gmr_alone" else "episodes.json")
        if not f.exists():
            f = next(iter(sd.glob("eval_*.json")), None) or next(iter(sd.glob("*episodes*.json")))
        eps = json.loads(f.read_text()); eps = eps if isinstance(eps, list) else eps["episodes"]
        for e in eps:
            n += 1; ends[e["end_reason"]] += 1; ins += e["end_reason"] == "inserted"
            fmax = e.get("max_radial_force", 0.0) or 0.0; fm.append(fmax)
            hover += e["end_reason"] == "time_limit" and fmax < 1e-3
        p = sd / "progress.csv"
        if p.exists() and kind != "gmr_alone":
            rows = [r for r in csv.DictReader(open(p))]
            tr_last += rows[-10:]
            for r in rows:
                (tr_succ_eps if int(float(r["success"])) else tr_fail_eps).append(r)
    def m(rs, key, scale=1.0):
        return round(st.mean(float(r[key]) * scale for r in rs), 2) if rs else None
    print(kind, f"inserted {ins}/{n}", dict(ends), f"hover(time_limit, f<1mN) {hover}",
          f"mean f_max {round(1e3*st.mean(fm),1)} mN")
    if tr_last:
        print("   training: last 10 eps/seed: len", m(tr_last, "episode_length"), "f_r mN", m(tr_last, "max_radial_force", 1e3),
              "succ", sum(int(float(r["success"])) for r in tr_last), "/", len(tr_last),
              "| all eps: success", len(tr_succ_eps), "ret", m(tr_succ_eps, "return"), "len", m(tr_succ_eps, "episode_length"),
              "; not", len(tr_fail_eps), "ret", m(tr_fail_eps, "return"), "len", m(tr_fail_eps, "episode_length"))
