"""Generate a dataset, validate every layout written, print what was made."""

from __future__ import annotations

from pathlib import Path

from omegaconf import OmegaConf

from ..validate import validate
from .config import SynthConfig
from .generator import generate_dataset

CONFIG_DIR = Path(__file__).resolve().parents[3] / "configs"


def load_preset(name: str, **overrides) -> SynthConfig:
    """``configs/synth/<name>.yaml`` as a typed :class:`SynthConfig`, with dotted-key overrides applied."""
    path = CONFIG_DIR / "synth" / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (CONFIG_DIR / "synth").glob("*.yaml"))
        raise ValueError(f"unknown synthetic preset {name!r}; known: {known}")
    node = OmegaConf.merge(OmegaConf.structured(SynthConfig), OmegaConf.load(path),
                           OmegaConf.from_dotlist([f"{k}={v}" for k, v in overrides.items()]))
    return OmegaConf.to_object(node)


def synthesize(cfg: SynthConfig, out: str | Path, workers: int = 1, check: bool = True,
               echo=print) -> list[str]:
    """Generate ``cfg`` into ``out`` and (with ``check``) validate each layout; return every problem found."""
    summary = generate_dataset(cfg, out, workers=workers)
    echo(f"wrote the '{cfg.name}' synthetic dataset to {out} in {summary['seconds']:.1f} s "
         f"({cfg.scene.size[1]}x{cfg.scene.size[0]} px, seed {cfg.seed})")
    problems: list[str] = []
    for layout, splits in summary["layouts"].items():
        for split, counts in splits.items():
            rows = "" if counts["list_rows"] is None else f", {counts['list_rows']} list rows"
            echo(f"  {layout:<11} {split:<11} {counts['positives']:>4} positive, {counts['negatives']:>4} "
                 f"negative, {counts['frames']:>6} frames{rows}")
        if check:
            found = validate(Path(out) / layout, layout)
            problems += found
            echo(f"  {layout:<11} check:      " + ("clean" if not found else f"{len(found)} problem(s)"))
            for line in found:
                echo(f"    {line}")
    return problems
