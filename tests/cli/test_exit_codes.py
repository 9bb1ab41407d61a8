"""Every command's failure cases end with the README's exit codes: 1 the device, the link or the system; 2 a
usage error or bad input (and then nothing was started or written); one line on stderr, no traceback."""

from __future__ import annotations

import re
import socket
from pathlib import Path

import pytest
from helpers.cli import ROOT, Cli

pytestmark = pytest.mark.timeout(600)

MISSING_PORT = "/dev/ttyUSB-pneumo-missing"
POLES = ("--psi", "0.95", "--n", "2", "--observer-poles", "0.05,0.04,0.001")


def files(folder: Path) -> dict[str, Path]:
    """Inputs the cases refer to by name, made once per test in ``folder``."""
    made = {
        "bad_plant": folder / "bad_plant.toml",
        "not_db": folder / "not.db",
        "not_utf8": folder / "latin1.csv",
        "bad_campaign": folder / "bad_campaign.toml",
        "plant_campaign": folder / "plant_campaign.toml",
        "not_results": folder / "not_results",
        "model": folder / "model.json",
    }
    made["bad_plant"].write_text('kind = "nonlinear"\n[cylinder]\nbore_mm = -1.0\n')
    made["not_db"].write_text("this is text")
    made["not_utf8"].write_bytes("tick,pwm,force_n\n0,1,2\n1,\xe9,3\n".encode("latin-1"))
    made["bad_campaign"].write_text('[campaign]\nname = "Bad Name"\n')
    paper = (ROOT / "bench" / "campaigns" / "paper.toml").read_text()
    column = '[columns.experiment]\nplant = "nonlinear"'
    bad_bore = column + "\nplant_params = { cylinder = { bore_mm = -1.0 } }"
    assert column in paper
    made["plant_campaign"].write_text(paper.replace(column, bad_bore, 1))
    made["not_results"].mkdir()
    made["model"].write_text('{"not": "a model"}')
    return made


# (command line, exit code, a phrase of the message); {name} is one of files()
CASES: list[tuple[str, int, str]] = [
    ("frobnicate", 2, "invalid choice"),
    ("info --board 0x99", 2, "outside 0x00..0x7F"),
    (f"info --port {MISSING_PORT}", 1, "not found"),
    ("info --port socket://127.0.0.1:{free_port}", 1, "nothing listens there"),
    ("info --port nosuchscheme://x", 2, "cannot use port"),
    ("info --plant-params {bad_plant}", 2, "cylinder.bore_mm"),
    ("info --plant-params absent.toml", 2, "no such plant parameter file"),
    ("monitor --period 0", 2, "--period must be"),
    (f"monitor --port {MISSING_PORT}", 1, "not found"),
    ("set", 2, "nothing to set"),
    ("set --setpoint-mm 250", 2, "POSITION_SETPOINT"),
    ("set --reg PWM_DEADZONE", 2, "expected NAME=VALUE"),
    ("set --for 0 --mode idle", 2, "positive number of seconds"),
    (f"set --port {MISSING_PORT} --mode idle", 1, "not found"),
    ("export missing.db --csv", 2, "does not exist"),
    ("export {not_db} --csv", 2, "not a"),
    ("export {not_db}", 2, "--csv"),
    ("ports --frobnicate", 2, "unrecognized arguments"),
    ("identify", 2, "say which model"),
    ("identify --from-csv {not_utf8} --input pwm --output force_n --ts 0.01", 2, "not UTF-8"),
    ("identify --from-csv missing.csv --input pwm --output force_n --ts 0.01", 2, "not found"),
    ("identify --from-csv {not_utf8} --input pwm --output force_n", 2, "--from-csv needs --ts"),
    (f"identify --model force --port {MISSING_PORT}", 1, "not found"),
    ("identify --model force --reg FORCE_LIMIT=999", 2, "FORCE_LIMIT"),
    ("design missing.json " + " ".join(POLES), 2, "not found"),
    ("design {model} " + " ".join(POLES), 2, "model file"),
    ("design {bad_campaign} " + " ".join(POLES), 2, "not a model file"),
    ("design {model} --psi 0.95 --observer-poles x,1,2", 2, "not a number"),
    ("design {model} " + " ".join(POLES) + " --verify-step 10", 2, "--verify-step needs --apply"),
    ("calibrate --duties 0,300", 2, "duties must be 1..255"),
    ("calibrate --knee-command 255", 2, "knee command"),
    (f"calibrate --port {MISSING_PORT}", 1, "not found"),
    ("campaign run no-such-campaign", 2, "no built-in campaign"),
    ("campaign run {bad_campaign}", 2, "campaign.name"),
    ("campaign run {plant_campaign} --out {folder}/never", 2, "cylinder.bore_mm"),
    ("campaign check {plant_campaign}", 2, "cylinder.bore_mm"),
    ("campaign resume {not_results}", 2, "not a campaign results directory"),
    ("campaign report {not_results}", 2, "not a campaign results directory"),
    ("campaign list --frobnicate", 2, "unrecognized arguments"),
    ("campaign", 2, ""),
    ("bridge --mqtt http://broker", 2, "scheme 'http'"),
    (f"bridge --mqtt mqtt://127.0.0.1:1 --port {MISSING_PORT}", 1, "not found"),
]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@pytest.mark.parametrize(("command", "code", "phrase"), CASES, ids=[c[0].split(" {")[0][:60] for c in CASES])
def test_every_command_fails_with_the_documented_exit_code(
    cli: Cli, tmp_path: Path, command: str, code: int, phrase: str
) -> None:
    names = {k: str(v) for k, v in files(tmp_path).items()}
    text = command.format(**names, folder=tmp_path, free_port=free_port())
    out = cli.bench(*text.split())
    assert out.returncode == code, f"{text}: exit {out.returncode}\n{out.stderr}"
    assert phrase in out.stderr, out.stderr
    assert "Traceback" not in out.stderr
    words = text.split()
    if "--out" in words:
        assert not Path(words[words.index("--out") + 1]).exists(), "refused before anything was written"


@pytest.mark.parametrize(
    ("args", "code", "phrase"),
    [
        (("--frobnicate",), 2, "unrecognized arguments"),
        (("--plant-params", "absent.toml"), 2, "no such file"),
        (("--boards", "17"), 2, "--boards"),
        (("--tcp", "{busy}"), 1, ""),
    ],
    ids=["option", "plant-file", "boards", "tcp-busy"],
)
def test_the_emulator_fails_with_the_documented_exit_code(
    cli: Cli, args: tuple[str, ...], code: int, phrase: str
) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = str(taken.getsockname()[1])
        out = cli.run("emulator", *(a.replace("{busy}", busy) for a in args), timeout=60)
    assert out.returncode == code, out.stderr
    assert phrase in out.stderr and "Traceback" not in out.stderr


def test_the_readme_table_holds_the_codes_the_programs_use() -> None:
    from protocol.meta import EXIT_DEVICE_ERROR, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE

    readme = (ROOT / "README.md").read_text()
    table = readme[readme.index("### Exit codes") :].split("\n## ")[0]
    codes = {int(m) for m in re.findall(r"^\| (\d+) \|", table, re.MULTILINE)}
    assert codes == {EXIT_OK, EXIT_DEVICE_ERROR, EXIT_USAGE, EXIT_INTERRUPTED}
