"""Print the s002 table.json (issue 30) as the Markdown tables of EXPERIMENTS.md.

Usage: python docs/experiments/s002/table_md.py docs/experiments/s002/table.json
"""
import json
import sys

t = json.load(open(sys.argv[1]))
print(f"Trials finished: {t['progress']['trials_finished']} of {t['progress']['trials']}; "
      f"seeds finished per learner: {t['progress']['seeds_finished']}; evaluation seeds "
      f"disjoint from training seeds: {t['progress']['eval_seeds_disjoint_from_training']}.\n")
print("| method | task | metric | paper | ours | note |\n|---|---|---|---|---|---|")
for r in t["rows"]:
    ours = "—" if r["ours"] is None else f"{r['ours']:.1f}"
    paper = "—" if r["paper"] is None else f"{r['paper']:.0f}"
    print(f"| {r['method']} | {r['task']} | {r['metric']} | {paper} | {ours} | {r['note']} |")
print("\n| claim | paper | ours | test | p | holds |\n|---|---|---|---|---|---|")
for c in t["claims"]:
    p = "—" if c["p_value"] is None else f"{c['p_value']:.2g}"
    print(f"| {c['claim']} | {c['paper']} | {c['ours']} | {c['test']} | {p} | {c['holds']} |")
print(f"\nMachine: {t['machine']}")
