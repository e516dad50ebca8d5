"""drive-bench --nproc: env steps/s per process alone and N at once, and the scaling efficiency. The figures
mean something on N GPUs only; on the CPU the same processes run (a check of the code, not a result) and the
command line skips the section with its reason."""

from __future__ import annotations

import json

import pytest
import torch

from drive.benchmarks.scaling import scaling, skip_reason
from drive.cli import bench


@pytest.mark.slow  # three processes that each import torch: about 10 s on 2 cores
def test_two_processes_report_their_rates_and_the_efficiency():
    figures = scaling(2, device="cpu", steps=4, repeats=1, quick=True)
    assert figures["nproc"] == 2 and len(figures["env_steps_per_s_per_process"]) == 2
    assert figures["env_steps_per_s_alone"] > 0 and min(figures["env_steps_per_s_per_process"]) > 0
    assert figures["env_steps_per_s_total"] == pytest.approx(sum(figures["env_steps_per_s_per_process"]))
    assert figures["scaling_efficiency"] == pytest.approx(
        sum(figures["env_steps_per_s_per_process"]) / 2 / figures["env_steps_per_s_alone"])
    text = "\n".join(bench.scaling_lines(figures, None))
    assert "| scaling efficiency (mean per GPU / alone) | |" in text and "2 processes" in text


def test_on_the_cpu_the_scaling_section_says_why_it_skips():
    assert "measures the cores" in skip_reason(2, "cpu")
    if not torch.cuda.is_available() or torch.cuda.device_count() < 64:
        assert "needs 64 CUDA devices" in skip_reason(64, "cuda")
    text = "\n".join(bench.scaling_lines(None, skip_reason(2, "cpu")))
    assert text.startswith("scaling: skipped: --nproc 2 measures one process per GPU")


@pytest.mark.slow  # the agent section in its own process: about 10 s on 2 cores
def test_the_command_line_skips_scaling_on_the_cpu(tmp_path):
    out = tmp_path / "speed.json"
    assert bench.main(["--quick", "--repeats", "1", "--updates", "2", "--only", "agent", "--threads", "1",
                       "--nproc", "2", "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    assert "scaling" not in report and "measures the cores" in report["scaling_skipped"]
    assert "scaling: skipped: --nproc 2 measures one process per GPU" in out.with_suffix(".md").read_text()


@pytest.mark.gpu
def test_scaling_on_the_gpus(tmp_path):
    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    if count < 1:
        pytest.skip("needs CUDA devices: the scaling figures are per GPU")
    out = tmp_path / "speed.json"
    assert bench.main(["--device", "cuda", "--quick", "--repeats", "1", "--updates", "2", "--only", "agent",
                       "--nproc", str(max(count, 2)), "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    if count >= 2:
        assert report["scaling"]["nproc"] == count and 0 < report["scaling"]["scaling_efficiency"]
    else:
        assert "needs 2 CUDA devices" in report["scaling_skipped"]
