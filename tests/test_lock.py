"""The passcode of the controls (app/dashboard/lock.py) and the settings and CLI that ask for one."""

from __future__ import annotations

import logging

import pytest

from app.cli import build_parser, main
from app.commands.dashboard_options import dashboard_config_from_args
from app.dashboard.assets import DashboardError
from app.dashboard.lock import MIN_PASSCODE_CHARS, Passcode, is_loopback
from app.dashboard.server import ServerConfig

CODE = "correct-horse-9"


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_each_client_is_unlocked_only_by_the_passcode_it_entered():
    passcode = Passcode(CODE)
    assert passcode.required and not passcode.unlocked(1) and not passcode.unlocked(2)
    assert "wrong passcode" in (passcode.enter(1, "correct-horse-8") or "")
    assert not passcode.unlocked(1)
    assert passcode.enter(1, CODE) is None
    assert passcode.unlocked(1) and not passcode.unlocked(2)
    passcode.forget(1)
    assert not passcode.unlocked(1)
    assert passcode.failures == 1


def test_without_a_passcode_every_client_is_unlocked():
    passcode = Passcode(None)
    assert not passcode.required and passcode.unlocked(7) and passcode.enter(7, "") is None


def test_wrong_passcodes_are_rate_limited_counted_and_logged_rate_limited(caplog):
    clock = Clock()
    passcode = Passcode(CODE, max_failures=3, window_s=60.0, clock=clock)
    with caplog.at_level(logging.WARNING, logger="app.dashboard"):
        for i in range(3):
            clock.t = float(i)
            assert "wrong passcode" in (passcode.enter(5, f"guess-{i:04d}") or "")
        clock.t = 10.0
        assert passcode.enter(5, CODE) == "too many wrong passcodes; try again in 50 s"  # refused, not compared
        assert not passcode.unlocked(5)
        clock.t = 61.0  # the first failure left the window
        assert passcode.enter(5, CODE) is None
    assert passcode.failures == 4
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 2, lines  # one per reason in the 5 s period, however many attempts
    assert "rejected 1 sample (wrong)" in lines[0] and "(rate_limited)" in lines[1]


def test_one_address_cannot_lock_out_another():
    clock = Clock()
    passcode = Passcode(CODE, max_failures=6, max_failures_per_address=3, window_s=60.0, clock=clock)
    for i in range(5):  # one address floods: refused without comparing after its third failure
        clock.t = float(i)
        passcode.enter(1, f"guess-{i:04d}", "198.51.100.7")
    assert passcode.enter(2, CODE, "198.51.100.7") == "too many wrong passcodes; try again in 56 s"
    assert passcode.enter(3, CODE, "192.0.2.10") is None  # the operator's address is not held back
    for i, address in enumerate(("203.0.113.1", "203.0.113.2", "203.0.113.3")):  # 6 failures over all now
        assert "wrong passcode" in (passcode.enter(10 + i, "wrong-guess", address) or "")
    assert passcode.enter(20, CODE, "203.0.113.1") == "too many wrong passcodes; try again in 56 s"  # it failed
    assert passcode.enter(21, CODE, "192.0.2.11") is None  # an address that has not failed is still compared
    clock.t = 61.0  # the flood's first failure left the window
    assert passcode.enter(22, CODE, "198.51.100.7") is None
    assert passcode.unlocked(3) and passcode.unlocked(21) and not passcode.unlocked(2)


@pytest.mark.parametrize("code", ["short", "with space-123", "tab\there-123", ""])
def test_unusable_passcodes_are_refused(code):
    with pytest.raises(DashboardError, match=f"at least {MIN_PASSCODE_CHARS} printable characters"):
        Passcode(code)


def test_loopback_hosts():
    assert all(is_loopback(h) for h in ("127.0.0.1", "127.1.2.3", "::1", "localhost"))
    assert not any(is_loopback(h) for h in ("0.0.0.0", "192.168.1.10", "::", "lab-pc.local"))


def test_a_server_beyond_loopback_needs_a_passcode_or_an_explicit_no_passcode():
    with pytest.raises(DashboardError, match=r"host 0\.0\.0\.0 serves other machines: set a passcode .* --no-passcode"):
        ServerConfig(host="0.0.0.0")
    assert ServerConfig(host="0.0.0.0", passcode=CODE).passcode == CODE
    assert ServerConfig(host="0.0.0.0", no_passcode=True).passcode is None
    assert ServerConfig(host="127.0.0.1").passcode is None
    with pytest.raises(DashboardError, match="give one of them"):
        ServerConfig(host="0.0.0.0", passcode=CODE, no_passcode=True)


def test_the_cli_prints_a_random_passcode_beyond_loopback_and_none_on_loopback(capsys):
    parser = build_parser()
    config = dashboard_config_from_args(parser.parse_args(["serve", "--host", "0.0.0.0"]))
    code = config.server.passcode
    assert code is not None and len(code) >= MIN_PASSCODE_CHARS
    assert f"controls stay locked until it enters the passcode {code}" in capsys.readouterr().out
    again = dashboard_config_from_args(parser.parse_args(["serve", "--host", "0.0.0.0"])).server.passcode
    assert again != code
    assert dashboard_config_from_args(parser.parse_args(["serve"])).server.passcode is None
    opened = dashboard_config_from_args(parser.parse_args(["serve", "--host", "0.0.0.0", "--no-passcode"]))
    assert opened.server.passcode is None and opened.server.no_passcode
    given = dashboard_config_from_args(parser.parse_args(["demo", "--host", "0.0.0.0", "--passcode", CODE]))
    assert given.server.passcode == CODE and CODE not in capsys.readouterr().out  # a given one is not printed


def test_the_cli_refuses_to_start_with_an_unusable_or_contradictory_lock(capsys):
    assert main(["serve", "--host", "0.0.0.0", "--passcode", "1234"]) == 2
    err = capsys.readouterr().err
    assert "handmap serve: error: passcode: expected at least 8 printable characters" in err
    with pytest.raises(SystemExit) as exited:
        main(["serve", "--host", "0.0.0.0", "--passcode", CODE, "--no-passcode"])
    assert exited.value.code == 2
    assert "not allowed with argument --passcode" in capsys.readouterr().err
