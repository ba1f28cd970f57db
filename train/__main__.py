"""python -m train --env data/rte_case5_example --updates 3000 --out runs/case5

Trains SMAAC on the bundled simulator, keeps the best validation checkpoint, and exports it
(policy.onnx, model.json, parity.json) to --export (default models/<env>) when done.
"""
import argparse
import json
import sys

from .data import env_name


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m train", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", required=True, help="Grid2Op env folder (data/<name>)")
    ap.add_argument("--updates", type=int, default=5000, help="SAC updates (one per goal transition)")
    ap.add_argument("--out", help="run folder (logs, checkpoints); default runs/<env>")
    ap.add_argument("--export", help="model folder to export the best checkpoint to; default models/<env>")
    ap.add_argument("--no-export", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default="cpu", help="cpu or cuda")
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    ap.add_argument("--workers", type=int, default=1, help="training episodes played at once, each simulator in its own thread")
    ap.add_argument("--ray", metavar="ADDR", help="play the --workers rollouts on Ray actors of the cluster at ADDR (`local`: "
                    "start one here); the learner stays in this process (train/ray_workers.py)")
    ap.add_argument("--valid-every", type=int, default=500)
    ap.add_argument("--checkpoint-every", type=int, default=500)
    ap.add_argument("--learn-start", type=int, default=512, help="transitions collected before the first update")
    ap.add_argument("--config", help="JSON overriding network / SAC settings, e.g. '{\"width\": 64}'")
    ap.add_argument("--reconnection", choices=["any", "outside_goal"], default="any",
                    help="line reconnection rule of the agent: the paper's (outside_goal: only lines away from the "
                         "controllable substations) or also the others while no goal is executed (any)")
    ap.add_argument("--recovery-rho", type=float,
                    help="recovery rule (off by default): out of hazard, put one split substation back on bus 1 when "
                         "simulate says the max rho after it stays below this (e.g. 0.8); written to model.json")
    ap.add_argument("--demo-prob", type=float, default=0.0,
                    help="beyond the paper: probability that a training goal comes from the demonstrator (the cheapest "
                         "safe one-substation change that, kept to the end of the training window, beats the "
                         "reconnection rule alone); the actor learns from these by Q-filtered behaviour cloning "
                         "(weight bc_weight in --config). With --config '{\"demo_fixed\": true}' the demonstrator "
                         "is consistent: one goal for every window, the first-state candidate that scores best "
                         "on all training windows (train/demo.py)")
    ap.add_argument("--param", action="append", help="Grid2Op parameter override NAME=VALUE (repeatable)")
    ap.add_argument("--resume", action="store_true", help="continue from <out>/checkpoint.pt")
    ap.add_argument("--save-replay", action="store_true", help="store the replay buffer in checkpoints")
    args = ap.parse_args(argv)
    name = env_name(args.env)
    args.out = args.out or f"runs/{name}"
    from .loop import Trainer
    trainer = Trainer(args)
    best = trainer.train()
    if not args.no_export:
        from .export import export
        out = export(best, trainer.env_dir, args.export or f"models/{name}",
                     {"env_steps": trainer.counters["env_steps"], "seed": args.seed})
        print(f"exported {best} -> {out}")
    print(json.dumps({k: v for k, v in trainer.counters.items()}, default=str))


if __name__ == "__main__":
    sys.exit(main())
