"""The `report` and `view` subcommands (quadsim.cli.viz.register), run as a user runs them."""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import threading
import urllib.request

import pytest

from quadsim.cli import build_parser
from quadsim.cli.viz import register, view_command

CMD = [sys.executable, "-m", "quadsim.cli"]


def _run(*argv):
    parser = argparse.ArgumentParser(prog="quadsim")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(list(argv))
    return args, args.handler(args)


def _one_error_line(err: str, start: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"quadsim: error: {start}"), err
    assert "Traceback" not in err


def test_report_writes_the_page(medke6, tmp_path, capsys):
    _, rc = _run("report", str(medke6))
    assert rc == 0 and (medke6 / "report.html").is_file()
    assert capsys.readouterr().out.strip() == f"wrote {medke6 / 'report.html'}"
    _, rc = _run("report", str(medke6), "-o", str(tmp_path / "r" / "x.html"))
    assert rc == 0 and (tmp_path / "r" / "x.html").stat().st_size > 1_000_000


@pytest.mark.parametrize("argv, start", [
    (["report", "{tmp}/missing"], "{tmp}/missing: no such folder"),
    (["report", "{tmp}"], "{tmp}: no summary.json"),
    (["view", "{m6}", "{tmp}/missing", "--export", "{tmp}/x.html"], "{tmp}/missing: no such folder"),
    (["view", "{m6}", "--port", "70000", "--no-browser"], "--port: 70000 is not in 0..65535"),
    (["view", "{m6}", "--export", "{tmp}"], "--export: {tmp} is a folder"),
])
def test_bad_input_is_one_line_and_exit_2(medke6, tmp_path, argv, start):
    fill = {"tmp": str(tmp_path), "m6": str(medke6)}
    proc = subprocess.run(CMD + [a.format(**fill) for a in argv], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    _one_error_line(proc.stderr, start.format(**fill))


def test_port_in_use_is_an_input_error(medke6, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        _, rc = _run("view", str(medke6), "--port", str(port), "--no-browser")
    assert rc == 2
    _one_error_line(capsys.readouterr().err, f"--port: {port}: ")


def test_view_export_writes_a_standalone_file(medke6, circle, tmp_path, capsys):
    _, rc = _run("view", str(medke6), str(circle), "--export", str(tmp_path / "both.html"))
    assert rc == 0 and capsys.readouterr().out.strip() == f"wrote {tmp_path / 'both.html'}"
    text = (tmp_path / "both.html").read_text()
    assert '"label":"medke-6"' in text and '"label":"circle"' in text


def test_view_serves_until_stopped_in_process(medke6, capsys):
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["view", str(medke6), "--no-browser"])
    stop = threading.Event()
    result = {}
    th = threading.Thread(target=lambda: result.update(rc=view_command(args, stop=stop)))
    th.start()
    try:
        for _ in range(100):
            out = capsys.readouterr().out
            if out:
                break
            stop.wait(0.05)
        assert out.startswith("serving at http://127.0.0.1:")
        url = out.split()[2]
        assert b'id="quadsim-data"' in urllib.request.urlopen(url, timeout=5).read()
    finally:
        stop.set()
        th.join(timeout=10)
    assert result == {"rc": 0}


@pytest.mark.skipif(os.name != "posix", reason="SIGINT to a child process")
def test_view_subprocess_stops_on_ctrl_c(medke6):
    proc = subprocess.Popen(CMD + ["view", str(medke6), "--no-browser"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("serving at http://127.0.0.1:"), line + proc.stderr.read()
        port = int(line.split()[2].rsplit(":", 1)[1])
        assert urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5).status == 200
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
        assert "Traceback" not in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_fly_report_and_figure_options(tmp_path):
    from quadsim.io.results import write_results
    from quadsim.io.scenario import load_scenario
    from quadsim.run import simulate
    from quadsim.viz.report import write_report

    parser = build_parser()
    args = parser.parse_args(["fly", "medke-2", "--report", "--figures", "svg"])
    assert args.report and args.figures == "svg"
    assert parser.parse_args(["fly", "medke-2"]).figures == "png"
    with pytest.raises(SystemExit):
        parser.parse_args(["fly", "medke-2", "--figures", "jpg"])
    result = simulate(load_scenario("medke-2"))
    write_results(result, tmp_path)
    from quadsim.viz.plots import write_figures

    write_figures(result, tmp_path / "figures", fmt=args.figures)
    path = write_report(result, tmp_path)
    assert path == tmp_path / "report.html" and (tmp_path / "figures" / "position.svg").is_file()


def test_report_to_a_file_in_a_new_folder(medke6, tmp_path):
    from quadsim.viz.report import report_html, write_report_file

    path = write_report_file(medke6, tmp_path / "a" / "b.html")
    assert path == tmp_path / "a" / "b.html"
    assert path.read_text(encoding="utf-8") == report_html(medke6)
