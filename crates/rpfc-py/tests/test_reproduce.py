"""rpfc.reproduce writes what `rpfc reproduce` writes."""

import rpfc
from conftest import run_cli

# files that record when and how they were written
VARYING = {"provenance.json", "index.html", ".rpfc-output"}


# a small requirements file for the verification section (the shipped one, the default,
# takes ~100 CPU-s)
REQUIREMENTS = """[conditions]
plants = ["scenario"]
alpha = [0.0]

[[requirement]]
name = "dm-input"
metric = "dm"
bound = ">= 10 ms"
"""


def test_reproduce_equals_the_cli(cli, tmp_path):
    reqs = tmp_path / "r.toml"
    reqs.write_text(REQUIREMENTS)
    result = rpfc.reproduce(tmp_path / "py", requirements=reqs)
    assert result["out"] == str((tmp_path / "py").resolve())
    assert result["passed"] and [c["id"] for c in result["claims"]] == [1, 2, 3, 4]
    assert all(c["pass"] and c["statement"] and c["criterion"] for c in result["claims"])
    run_cli(cli, "reproduce", "--out", str(tmp_path / "cli"), "--requirements", str(reqs))
    files = sorted(p.relative_to(tmp_path / "py") for p in (tmp_path / "py").rglob("*") if p.is_file())
    cli_files = sorted(p.relative_to(tmp_path / "cli") for p in (tmp_path / "cli").rglob("*") if p.is_file())
    assert files == cli_files
    for rel in files:
        if rel.name not in VARYING:
            assert (tmp_path / "py" / rel).read_bytes() == (tmp_path / "cli" / rel).read_bytes(), rel
    # re-runnable: it replaces its own report
    assert (tmp_path / "py" / "verification" / "pfc-ndo" / "matrix.csv").is_file()
    assert rpfc.reproduce(tmp_path / "py", seed=2, requirements=str(reqs))["out"] == result["out"]
