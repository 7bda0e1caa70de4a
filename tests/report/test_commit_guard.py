"""A table into the committed results/ folder is refused from uncommitted code or configs (tmp git repos)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pandas as pd
import pytest
from omegaconf import OmegaConf

from mind.report import commit_guard
from mind.report.callbacks import AggregateTablesCallback
from mind.report.commit_guard import UncommittedChangesError, check_committed_table, uncommitted_changes
from mind.report.tables import main as tables_main
from mind.report.tables import write_table

SPEC = {
    "name": "demo",
    "rows": [{"name": "method", "source": "planner"}],
    "columns": [{"key": "v", "metric": "m/value", "header": "value"}],
}


def _git(repo: Path, *args: str) -> None:
    subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=repo, check=True,
                   capture_output=True)


@pytest.fixture
def repo(tmp_path: Path) -> Path:
    """A committed checkout: mind/, conf/, train.py, evaluate.py, README.md, results/."""
    root = tmp_path / "repo"
    for rel, text in {"mind/a.py": "x = 1\n", "conf/a.yaml": "a: 1\n", "train.py": "", "evaluate.py": "",
                      "README.md": "# r\n", "results/README.md": "# results\n"}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    _git(root, "init", "-q")
    _git(root, "add", ".")
    _git(root, "commit", "-q", "-m", "init")
    return root


def test_a_clean_checkout_writes_into_results_and_below(repo: Path) -> None:
    assert uncommitted_changes(repo) == ()
    for folder in (repo / "results", repo / "results" / "ablations" / "x"):
        assert check_committed_table("t", folder, repo=repo) is None


@pytest.mark.parametrize(
    ("rel", "staged"),
    [("mind/a.py", False), ("conf/a.yaml", True), ("train.py", False), ("evaluate.py", True)],
    ids=["mind", "conf-staged", "train.py", "evaluate.py-staged"],
)
def test_uncommitted_code_or_config_is_refused_with_the_files_named(repo: Path, rel: str, staged: bool) -> None:
    (repo / rel).write_text("changed = True\n")
    if staged:
        _git(repo, "add", rel)
    with pytest.raises(UncommittedChangesError, match=rf"table t: not written into .*{rel}.*allow_dirty=true"):
        check_committed_table("t", repo / "results" / "ablations" / "x", repo=repo)
    note = check_committed_table("t", repo / "results", allow_dirty=True, repo=repo)
    assert note is not None and rel in note and "allow_dirty" in note


def test_deleted_and_renamed_tracked_files_count(repo: Path) -> None:
    (repo / "mind" / "a.py").unlink()
    assert [line.split()[-1] for line in uncommitted_changes(repo)] == ["mind/a.py"]
    _git(repo, "checkout", "-q", "--", "mind/a.py")
    _git(repo, "mv", "conf/a.yaml", "conf/b.yaml")
    assert "conf/b.yaml" in uncommitted_changes(repo)[0]


def test_untracked_files_and_changes_elsewhere_do_not_count(repo: Path) -> None:
    (repo / "README.md").write_text("edited\n")
    (repo / "results" / "README.md").write_text("edited\n")
    (repo / "mind" / "new_untracked.py").write_text("")
    assert uncommitted_changes(repo) == ()
    assert check_committed_table("t", repo / "results", repo=repo) is None


def test_other_folders_are_never_checked(repo: Path, tmp_path: Path) -> None:
    (repo / "mind" / "a.py").write_text("changed\n")
    assert check_committed_table("t", tmp_path / "quick", repo=repo) is None
    assert check_committed_table("t", repo / "results_elsewhere", repo=repo) is None


def test_outside_a_git_checkout_nothing_can_be_checked(tmp_path: Path) -> None:
    plain = tmp_path / "plain"
    (plain / "results").mkdir(parents=True)
    with pytest.raises(UncommittedChangesError, match="git"):
        check_committed_table("t", plain / "results", repo=plain)
    assert "no committed revision" in check_committed_table("t", plain / "results", allow_dirty=True, repo=plain)
    with pytest.raises(ValueError, match="allow_dirty"):
        check_committed_table("t", plain / "results", allow_dirty="yes", repo=plain)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------------
# write_table, the CLI and the Hydra callback refuse; allowed, the header says so
# ------------------------------------------------------------------------------------------------


def _sweep(root: Path) -> Path:
    """One complete job (planner=aime, m/value 2.0) in a sweep dir."""
    job = root / "sweep" / "planner=aime"
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text(OmegaConf.to_yaml(["planner=aime"]))
    (job / "metrics.json").write_text(json.dumps({"m": {"value": 2.0}}))
    (job / "record.json").write_text(json.dumps({"status": "complete", "metrics": {"m": {"value": 2.0}}}))
    return root / "sweep"


@pytest.fixture
def dirty_repo(repo: Path, monkeypatch) -> Path:
    """``repo`` as this checkout's REPO_ROOT, with an uncommitted change under mind/."""
    monkeypatch.setattr(commit_guard, "REPO_ROOT", repo)
    (repo / "mind" / "a.py").write_text("changed\n")
    return repo


def test_write_table_refuses_before_writing_and_marks_an_allowed_table(dirty_repo: Path, tmp_path: Path) -> None:
    from mind.report.table_spec import TableSpec

    spec, sweep = TableSpec.from_mapping(SPEC), _sweep(tmp_path)
    with pytest.raises(UncommittedChangesError, match="mind/a.py"):
        write_table(spec, sweep, dirty_repo / "results")
    assert not (dirty_repo / "results" / "demo.md").exists()
    paths = write_table(spec, sweep, dirty_repo / "results", allow_dirty=True)
    md = paths.markdown.read_text()
    assert "- note: written with uncommitted changes to tracked files under mind/" in md and "mind/a.py" in md
    assert pd.read_csv(paths.csv)["v"].tolist() == [2.0]
    # elsewhere: written, no note
    assert "- note:" not in write_table(spec, sweep, tmp_path / "elsewhere").markdown.read_text()


def test_the_rebuild_command_refuses_with_exit_status_1(dirty_repo: Path, tmp_path: Path, caplog) -> None:
    spec_path = tmp_path / "demo.yaml"
    spec_path.write_text(OmegaConf.to_yaml(SPEC))
    args = [str(_sweep(tmp_path)), "--spec", str(spec_path), "--results-dir", str(dirty_repo / "results")]
    assert tables_main(args) == 1 and "not written into" in caplog.text
    assert tables_main([*args, "--allow-dirty"]) == 0 and (dirty_repo / "results" / "demo.md").is_file()


def _multirun_config(sweep: Path, cwd: Path):
    return OmegaConf.create({"hydra": {"sweep": {"dir": str(sweep)}, "runtime": {"cwd": str(cwd)}}})


def test_the_sweep_is_refused_before_any_job_and_its_table_after(dirty_repo: Path, tmp_path: Path) -> None:
    sweep = _sweep(tmp_path)
    callback = AggregateTablesCallback(spec=SPEC, results_dir="results", strict=True)
    with pytest.raises(SystemExit, match="no job was started"):
        callback.on_multirun_start(_multirun_config(sweep, dirty_repo))
    with pytest.raises(SystemExit, match="1 table aggregation"):  # an edit made while the jobs ran
        callback.on_multirun_end(_multirun_config(sweep, dirty_repo))
    assert callback.written == [] and not (dirty_repo / "results" / "demo.md").exists()
    allowed = AggregateTablesCallback(spec=SPEC, results_dir="results", strict=True, allow_dirty=True)
    allowed.on_multirun_start(_multirun_config(sweep, dirty_repo))
    allowed.on_multirun_end(_multirun_config(sweep, dirty_repo))
    assert "- note: written with uncommitted changes" in allowed.written[0].markdown.read_text()
    # the quick reproduction's folder outside the checkout: no check
    quick = AggregateTablesCallback(spec=SPEC, results_dir=str(tmp_path / "quick"), strict=True)
    quick.on_multirun_start(_multirun_config(sweep, dirty_repo))
    quick.on_multirun_end(_multirun_config(sweep, dirty_repo))
    assert quick.written[0].markdown.is_file()
    with pytest.raises(ValueError, match="allow_dirty"):
        AggregateTablesCallback(spec=SPEC, allow_dirty="true")  # type: ignore[arg-type]
