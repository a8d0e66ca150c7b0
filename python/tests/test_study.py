"""Sweeps from Python give the CLI's rows, here and on a Dask LocalCluster."""

import os
import subprocess

import pandas as pd
import pytest

import swarmflow

SWEEP = """scenario = "paper/fig09"
seeds = [0, 2]
[vary]
"swarm.view" = ["front", "all"]
"sim.duration" = [0.4, 0.8]
"""


@pytest.fixture()
def sweep_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SWEEP)
    return p


def cli_rows(sweep_file, out):
    binary = os.environ.get("SWARMFLOW_BIN")
    if not binary:
        pytest.skip("SWARMFLOW_BIN is not set (the CLI to compare with)")
    subprocess.run([binary, "sweep", str(sweep_file), "--out", str(out), "-q"], check=True)
    return pd.read_csv(out / "runs.csv")


def test_sweep_rows_equal_the_clis(sweep_file, tmp_path):
    df = swarmflow.sweep(sweep_file)
    assert len(df) == 8
    assert list(df.columns[:4]) == ["run", "swarm.view", "sim.duration", "seed"]
    cli = cli_rows(sweep_file, tmp_path / "cli")
    assert list(df.columns) == list(cli.columns)
    pd.testing.assert_frame_equal(df, cli, check_dtype=False, rtol=1e-15)


def test_sweep_on_a_local_dask_cluster_gives_the_same_rows(sweep_file, tmp_path):
    pytest.importorskip("dask.distributed")
    here = swarmflow.sweep(sweep_file)
    out = tmp_path / "o"
    there = swarmflow.sweep(sweep_file, out=out, client="local")
    pd.testing.assert_frame_equal(here, there)
    # The folder is a CLI sweep's: the CLI resumes it without running.
    assert (out / "runs.csv").is_file() and (out / "runs" / "c0-s0" / "metrics.json").is_file()
    binary = os.environ.get("SWARMFLOW_BIN")
    if binary:
        r = subprocess.run([binary, "sweep", str(sweep_file), "--out", str(out), "-q"], capture_output=True, text=True, check=True)
        assert "(0 run now, 8 already finished" in r.stderr


def test_a_bad_sweep_file_names_its_line(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('scenario = "paper/fig09"\nseeds = -1\n')
    with pytest.raises(swarmflow.ScenarioError, match="bad.toml:2: seeds"):
        swarmflow.sweep(p)
