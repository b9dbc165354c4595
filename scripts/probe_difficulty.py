"""Probe how hard the synthetic world is: a small LSTM at L=32 on unseen test subjects.

Usage::

    .venv/bin/python scripts/probe_difficulty.py                       # the default difficulty
    .venv/bin/python scripts/probe_difficulty.py --difficulty 0.2 0.5 0.8 1.0
    .venv/bin/python scripts/probe_difficulty.py --difficulty 0.5 --data-seeds 0 1 2 --runs 2
    .venv/bin/python scripts/probe_difficulty.py --dataset data/demo   # an existing dataset

For each difficulty (and each dataset seed) it generates the dataset in a temporary folder
(``generate_dataset(out, minutes=64, subjects=8, seed=..., config=SynthConfig(difficulty=d))``,
about 20-30 s on 2 cores), reads every recording at the canonical 10 Hz
(``neme.io.mcap.read_recording``), cuts windows of ``L`` frames of the 24-dim action (21 joints
+ 3 walking commands) labelled with the behaviour at the window's last frame (stride 1 on the
train subjects, ``--test-stride`` on validation/test), normalises with the train statistics and
trains a small LSTM classifier (Linear 24->64, LSTM(64, 64), Linear 64->7 on the last step;
AdamW lr 1e-3, batch 256, Gaussian input noise sigma 0.01, early stopping on the validation
subject). It prints, on the test subjects (never seen in training or validation): accuracy,
macro-F1, per-class F1, the confusion matrix (rows = truth, columns = prediction) and the
"always still" baseline accuracy; at the end a summary table (mean over data seeds and runs).

The model is local to this script on purpose (the probe measures the data, not the model code),
so the numbers do not move when ``neme.classifier.models`` changes.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

NAMES = ("wave", "shake", "pick", "walk", "pick_walk", "still", "pick_still")
C = len(NAMES)


# --- data -----------------------------------------------------------------------------------


def load_split(root: Path) -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
    """``{split: [(action (T, 24), labels (T,)), ...]}`` at 10 Hz from a synthetic dataset."""
    from neme.workspace import SPLITS, Workspace

    ws = Workspace(root)
    out: dict[str, list] = {s: [] for s in SPLITS}
    for split in SPLITS:
        for rec in ws.read_split(split):
            out[split].append((np.asarray(rec.action, np.float32), rec.frame_labels()))
    return out


def windows(
    recs: list[tuple[np.ndarray, np.ndarray]], L: int, stride: int
) -> tuple[np.ndarray, np.ndarray]:
    xs, ys = [], []
    for x, y in recs:
        if len(x) < L:
            continue
        ends = np.arange(L - 1, len(x), stride)
        ok = y[ends] >= 0
        ends = ends[ok]
        idx = ends[:, None] - np.arange(L - 1, -1, -1)[None, :]
        xs.append(x[idx])
        ys.append(y[ends])
    return np.concatenate(xs), np.concatenate(ys)


# --- model ----------------------------------------------------------------------------------


def make_model(hidden: int = 64):
    import torch
    from torch import nn

    class LSTMClassifier(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.inp = nn.Linear(24, hidden)
            self.lstm = nn.LSTM(hidden, hidden, batch_first=True)
            self.out = nn.Linear(hidden, C)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            h, _ = self.lstm(self.inp(x))
            return self.out(h[:, -1])

    return LSTMClassifier()


def predict(model, x: np.ndarray, batch: int = 2048) -> np.ndarray:
    import torch

    model.eval()
    out = []
    with torch.no_grad():
        for i in range(0, len(x), batch):
            out.append(model(torch.from_numpy(x[i : i + batch])).argmax(1).numpy())
    return np.concatenate(out)


def train(
    xtr,
    ytr,
    xva,
    yva,
    *,
    seed: int,
    epochs: int,
    patience: int,
    noise: float,
    lr: float = 1e-3,
    batch: int = 256,
    verbose: bool = False,
):
    import torch
    from torch import nn

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = make_model()
    opt = torch.optim.AdamW(model.parameters(), lr=lr)
    lossf = nn.CrossEntropyLoss()
    xt, yt = torch.from_numpy(xtr), torch.from_numpy(ytr.astype(np.int64))
    xv, yv = torch.from_numpy(xva), torch.from_numpy(yva.astype(np.int64))
    best, best_state, bad = np.inf, None, 0
    for ep in range(epochs):
        model.train()
        perm = torch.from_numpy(rng.permutation(len(xt)))
        for i in range(0, len(perm), batch):
            b = perm[i : i + batch]
            xb = xt[b]
            if noise > 0:
                xb = xb + noise * torch.randn_like(xb)
            opt.zero_grad()
            loss = lossf(model(xb), yt[b])
            loss.backward()
            opt.step()
        model.eval()
        with torch.no_grad():
            vl = sum(
                lossf(model(xv[i : i + 2048]), yv[i : i + 2048]).item() * len(yv[i : i + 2048])
                for i in range(0, len(xv), 2048)
            ) / len(xv)
        if verbose:
            va = float((predict(model, xva) == yva).mean())
            print(f"    epoch {ep + 1}: val loss {vl:.3f} acc {va:.3f}")
        if vl < best - 1e-4:
            best, bad = vl, 0
            best_state = {k: v.clone() for k, v in model.state_dict().items()}
        else:
            bad += 1
            if bad >= patience:
                break
    model.load_state_dict(best_state)
    return model


# --- measures -------------------------------------------------------------------------------


def confusion(y: np.ndarray, p: np.ndarray) -> np.ndarray:
    m = np.zeros((C, C), np.int64)
    np.add.at(m, (y, p), 1)
    return m


def f1s(m: np.ndarray) -> np.ndarray:
    tp = np.diag(m).astype(float)
    prec = tp / np.maximum(m.sum(0), 1)
    rec = tp / np.maximum(m.sum(1), 1)
    return np.where(prec + rec > 0, 2 * prec * rec / np.maximum(prec + rec, 1e-12), 0.0)


def print_confusion(m: np.ndarray) -> None:
    short = ("wave", "shake", "pick", "walk", "p_walk", "still", "p_still")
    print("      truth \\ pred " + " ".join(f"{s:>7}" for s in short))
    for i, row in enumerate(m):
        print(f"      {short[i]:>12} " + " ".join(f"{v:>7d}" for v in row))


# --- main -----------------------------------------------------------------------------------


def probe(root: Path, args, label: str) -> list[dict]:
    data = load_split(root)
    L = args.window
    xtr, ytr = windows(data["train"], L, args.train_stride)
    xva, yva = windows(data["validation"], L, args.test_stride)
    xte, yte = windows(data["test"], L, args.test_stride)
    flat = xtr.reshape(-1, xtr.shape[-1])
    mu, sd = flat.mean(0), flat.std(0) + 1e-3
    xtr, xva, xte = [((x - mu) / sd).astype(np.float32) for x in (xtr, xva, xte)]
    still = NAMES.index("still")
    base = float((yte == still).mean())
    print(
        f"  {label}: windows train {len(xtr)}, val {len(xva)}, test {len(xte)}; "
        f"always-still baseline {100 * base:.1f} %"
    )
    results = []
    for run in range(args.runs):
        t0 = time.time()
        model = train(
            xtr,
            ytr,
            xva,
            yva,
            seed=run,
            epochs=args.epochs,
            patience=args.patience,
            noise=args.noise,
            verbose=args.verbose,
        )
        p = predict(model, xte)
        m = confusion(yte, p)
        f = f1s(m)
        present = m.sum(1) > 0
        acc = float(np.trace(m) / m.sum())
        mf1 = float(f[present].mean())
        val_acc = float((predict(model, xva) == yva).mean())
        print(
            f"  run {run}: test accuracy {100 * acc:.1f} %, macro-F1 {100 * mf1:.1f} % "
            f"(validation accuracy {100 * val_acc:.1f} %; {time.time() - t0:.0f} s)"
        )
        print("    per-class F1: " + ", ".join(f"{n} {100 * v:.0f}" for n, v in zip(NAMES, f)))
        if not args.quiet:
            print_confusion(m)
        results.append({"acc": acc, "f1": mf1, "base": base, "per_class": f, "confusion": m})
    return results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--difficulty",
        type=float,
        nargs="+",
        default=None,
        help="difficulties to probe (default: SynthConfig()'s default)",
    )
    ap.add_argument("--data-seeds", type=int, nargs="+", default=[0], help="dataset seeds")
    ap.add_argument("--runs", type=int, default=1, help="training runs (weight seeds) per dataset")
    ap.add_argument("--minutes", type=float, default=64)
    ap.add_argument("--subjects", type=int, default=8)
    ap.add_argument("--window", type=int, default=32, help="window length L (10 Hz frames)")
    ap.add_argument("--test-stride", type=int, default=2)
    ap.add_argument(
        "--train-stride",
        type=int,
        default=1,
        help="stride of the train windows (1 = every frame; 2-4 for a quicker probe)",
    )
    ap.add_argument("--epochs", type=int, default=12)
    ap.add_argument("--patience", type=int, default=3)
    ap.add_argument("--noise", type=float, default=0.01, help="Gaussian input noise sigma")
    ap.add_argument(
        "--dataset",
        type=Path,
        default=None,
        help="probe this existing dataset folder instead of generating",
    )
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quiet", action="store_true", help="no confusion matrices")
    ap.add_argument("--verbose", action="store_true", help="per-epoch validation")
    args = ap.parse_args()

    import torch

    torch.set_num_threads(2)
    from neme.synth import SynthConfig, generate_dataset

    summary = []
    if args.dataset is not None:
        res = probe(args.dataset, args, str(args.dataset))
        summary.append((str(args.dataset), res))
    else:
        for d in args.difficulty or [SynthConfig().difficulty]:
            res = []
            for ds in args.data_seeds:
                with tempfile.TemporaryDirectory(prefix="neme-probe-") as tmp:
                    t0 = time.time()
                    root = generate_dataset(
                        Path(tmp) / "data",
                        minutes=args.minutes,
                        subjects=args.subjects,
                        seed=ds,
                        config=SynthConfig(difficulty=d),
                        progress=False,
                        workers=args.workers,
                    )
                    print(
                        f"difficulty {d}, dataset seed {ds}: generated in {time.time() - t0:.1f} s"
                    )
                    res += probe(root, args, f"difficulty {d} seed {ds}")
            summary.append((f"{d}", res))

    print("\nsummary (test subjects, unseen; mean +- std over data seeds x runs)")
    print(f"| difficulty | LSTM L={args.window} accuracy | macro-F1 | always still |")
    print("|---|---|---|---|")
    for name, res in summary:
        a = np.array([r["acc"] for r in res]) * 100
        f = np.array([r["f1"] for r in res]) * 100
        b = np.array([r["base"] for r in res]) * 100
        print(
            f"| {name} | {a.mean():.1f} +- {a.std():.1f} % | {f.mean():.1f} +- {f.std():.1f} % | "
            f"{b.mean():.1f} % |"
        )
    for name, res in summary:
        pc = np.mean([r["per_class"] for r in res], axis=0) * 100
        print(f"per-class F1 at {name}: " + ", ".join(f"{n} {v:.0f}" for n, v in zip(NAMES, pc)))


if __name__ == "__main__":
    main()
