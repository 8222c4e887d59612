"""`jaxplan export RUN_DIR --out DIR` (`python -m jaxplan.export`): a trained policy as serialized JAX programs.

What the folder holds is told in `jaxplan.deploy.export`."""

from __future__ import annotations

import os
import sys

from jaxplan.cli.common import CHOSEN, OneLineParser, add_member_argument, one_line_errors
from jaxplan.deploy import methods
from jaxplan.deploy.export import export


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="jaxplan export", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", help="a training run's folder (config.json and a checkpoint), or pretrained:NAME")
    parser.add_argument("--out", default=None, help="output folder (default: RUN_DIR/export)")
    add_member_argument(parser, allowed=(CHOSEN,))
    parser.add_argument("--platforms", default="cpu",
                        help="comma-separated jax.export platforms: cpu, cuda, rocm, tpu")
    return parser


@one_line_errors
def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    folder = methods.run_folder(args.run_dir, flag="RUN_DIR")
    if folder is None:
        raise ValueError(f"{args.run_dir} is a planner: export takes a trained run's folder")
    platforms = tuple(args.platforms.split(","))
    unknown = [p for p in platforms if p not in PLATFORMS]
    if unknown:
        raise ValueError(f"--platforms must be among {', '.join(PLATFORMS)}, got {', '.join(unknown)}")
    member = methods.resolve_member(folder, args.seed_index)
    out = args.out or os.path.join(args.run_dir if folder == args.run_dir else ".", "export")
    meta = export(folder, out, member, platforms)
    print(f"exported {args.run_dir} member {member} of {meta['source']['members']} (env step "
          f"{meta['source']['env_steps']}) to {out}: {', '.join(meta['programs'].values())}, policy.json, "
          "load_policy.py")
    return 0


PLATFORMS = ("cpu", "cuda", "rocm", "tpu")


if __name__ == "__main__":
    sys.exit(main())
