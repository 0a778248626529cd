#!/usr/bin/env python
"""Train the conditional-VAE sampler on a dataset (made here, or reused when it exists).

    python scripts/train_sampler.py --family shelf --problems 200 --epochs 30 --out models/shelf

Writes DIR/sampler.pt (the model, its config, the robot, the scene encoding and the dataset's hash),
TensorBoard logs in DIR/tb (``tensorboard --logdir DIR/tb``), and uses the dataset in DIR/dataset
unless --dataset names another folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cli import fail  # noqa: E402

from envs import Robot  # noqa: E402
from learning.cvae import CVAEConfig, SamplerFileError, train  # noqa: E402
from learning.dataset import DatasetConfig, DatasetError, load_dataset, make_dataset  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--family", required=True)
    parser.add_argument("--problems", type=int, required=True)
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--dataset", default=None, help="dataset folder (default OUT/dataset)")
    parser.add_argument("--queries", default="blocked", choices=("blocked", "reach-in"),
                        help="blocked: random start/goal with a blocked straight segment; reach-in (shelf): "
                             "flange inside two shelf compartments")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--latent", type=int, default=4)
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    out = Path(args.out)
    folder = Path(args.dataset) if args.dataset else out / "dataset"
    try:
        config = DatasetConfig(family=args.family, problems=args.problems, seed=args.seed, queries=args.queries)
        make_dataset(folder, config, workers=args.workers)
        dataset = load_dataset(folder)
        result = train(dataset, Robot.load(config.robot), epochs=args.epochs, batch=args.batch, lr=args.lr,
                       config=CVAEConfig(latent=args.latent), seed=args.seed, log_dir=out / "tb")
        result.sampler.save(out / "sampler.pt")
    except (ValueError, DatasetError, SamplerFileError) as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        fail("interrupted; the dataset written so far is kept and no model was saved")
    print(f"trained on {len(dataset.states)} states of {len(dataset.starts)} solved problems in "
          f"{result.seconds:.1f} s; final loss {result.losses[-1]:.4f}; wrote {out / 'sampler.pt'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
