"""Ship a trained policy inside the package: tipcue/policies/trained/NAME.pt (+ NAME.json).

Writes the policy network's weights only (no optimizer, no value net) and a JSON card with the env
settings it needs, the training config it came from and, when given, an evaluation written by
train/evaluate.py. The Markdown model card NAME.md beside them is written by hand (see ring6.md).

    python train/export_policy.py --checkpoint runs/ring6-bc-ppo/checkpoint.pt --name ring6 \\
        --description "..." --evaluation docs/eval/ring6.json --extra recipe="BC from greedy + PPO"
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout

from tipcue.argtypes import key_value  # noqa: E402

TRAINED = Path(__file__).resolve().parent.parent / "tipcue" / "policies" / "trained"


def read_evaluation(path: str) -> dict:
    """The summary of a train/evaluate.py --out JSON, or a LoadError naming the file."""
    from tipcue.rl.checkpoint import LoadError, load_error_reason

    expected = "the --out JSON of train/evaluate.py"
    try:
        return json.loads(Path(path).read_text())["summary"]
    except FileNotFoundError:
        raise LoadError(f"{path}: no such file; expected {expected}") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise LoadError(f"{path}: not readable ({load_error_reason(exc)}); expected {expected}") from None


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="train/export_policy.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--name", required=True, help="registry name, e.g. ring6 (lower case, no ':')")
    p.add_argument("--description", required=True)
    p.add_argument("--evaluation", action="append", default=[],
                   help="a train/evaluate.py --out JSON to embed (its summary); repeatable: several go in "
                        "the card's 'evaluations' list")
    p.add_argument("--extra", action="append", type=key_value, default=[], metavar="KEY=VALUE",
                   help="more card fields (repeatable)")
    p.add_argument("--out-dir", default=str(TRAINED))
    args = p.parse_args(argv)
    from tipcue.rl.checkpoint import LoadError
    from tipcue.rl.shipped import export_policy

    card = {"description": args.description, **dict(args.extra)}
    try:
        if len(args.evaluation) == 1:
            card["evaluation"] = read_evaluation(args.evaluation[0])
        elif args.evaluation:
            card["evaluations"] = [read_evaluation(path) for path in args.evaluation]
        pt, js = export_policy(args.checkpoint, args.out_dir, args.name, card)
    except LoadError as exc:  # a missing or damaged file: one line that names it
        p.exit(2, f"{p.prog}: error: {exc}\n")
    print(f"wrote {pt} ({pt.stat().st_size / 1e3:.0f} kB) and {js}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
