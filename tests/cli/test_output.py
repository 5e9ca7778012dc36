"""Staged output folders: checked first, filled at the end, Ctrl-C deferred while moving."""

import signal

import pytest

import cobot_design.cli._output as output
from cobot_design.cli._output import MARKER, CLIError, OutputDir, check_output_file


def test_files_appear_only_on_success(tmp_path):
    out = tmp_path / "a" / "b"
    with OutputDir(out, "test") as o:
        assert o.stage.parent == out and o.stage.name.startswith("INCOMPLETE-test-")
        (o.stage / "sub").mkdir()
        (o.stage / "sub" / "x.txt").write_text("x")
        ext = o.file(tmp_path / "elsewhere" / "j.json")
        ext.write_text("{}")
        assert not (out / "sub").exists()
    assert (out / "sub" / "x.txt").read_text() == "x"
    assert (tmp_path / "elsewhere" / "j.json").read_text() == "{}"
    assert o.final(o.stage / "sub" / "x.txt") == out / "sub" / "x.txt"
    assert sorted(p.name for p in out.iterdir()) == ["sub"]


def test_failure_removes_the_stage_and_the_folders_it_created(tmp_path):
    with pytest.raises(RuntimeError), OutputDir(tmp_path / "new" / "deep", "test") as o:
        (o.stage / "x.txt").write_text("x")
        raise RuntimeError("fail")
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_while_moving_is_deferred_until_the_files_are_in(tmp_path, monkeypatch):
    moved = []
    real_move = output._move

    def move(src, dst):
        if not moved:
            signal.raise_signal(signal.SIGINT)  # to this thread: os.kill may land on another
            assert (dst.parent / MARKER).is_file()  # marked while files move
        real_move(src, dst)
        moved.append(dst.name)

    monkeypatch.setattr(output, "_move", move)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt), OutputDir(out, "test") as o:  # noqa: PT012
        for name in ("a", "b", "c"):
            (o.stage / name).write_text(name)
    assert moved == ["a", "b", "c"]  # all moved before the interrupt was raised
    assert sorted(p.name for p in out.iterdir()) == ["a", "b", "c"]  # no marker, no stage


def test_bad_outputs_refused_before_the_work(tmp_path):
    f = tmp_path / "f"
    f.write_text("")
    with pytest.raises(CLIError, match="--out .* exists and is not a folder"):
        OutputDir(f, "test")
    with pytest.raises(CLIError, match=r"--json .* is a folder; give a file name"):
        check_output_file(tmp_path, "--json")
    with pytest.raises(CLIError, match=r"--json .*f/x.json.*is a file, not a folder"):
        check_output_file(f / "x.json", "--json")
    assert check_output_file(tmp_path / "new" / "x.json", "--json").name == "x.json"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]  # the probes left nothing


class _Terminated(Exception):
    pass


def test_sigterm_while_moving_is_deferred_until_the_files_are_in(tmp_path, monkeypatch):
    # the CLI turns SIGTERM into an exception (cli.main); during the moves it waits
    def handler(signum, frame):
        raise _Terminated()

    old = signal.signal(signal.SIGTERM, handler)
    moved = []
    real_move = output._move

    def move(src, dst):
        if not moved:
            signal.raise_signal(signal.SIGTERM)
        real_move(src, dst)
        moved.append(dst.name)

    monkeypatch.setattr(output, "_move", move)
    out = tmp_path / "out"
    try:
        with pytest.raises(_Terminated), OutputDir(out, "test") as o:  # noqa: PT012
            for name in ("a", "b", "c"):
                (o.stage / name).write_text(name)
    finally:
        signal.signal(signal.SIGTERM, old)
    assert moved == ["a", "b", "c"]
    assert sorted(p.name for p in out.iterdir()) == ["a", "b", "c"]  # no marker, no stage


def test_a_marker_that_is_a_symlink_is_refused_and_its_target_untouched(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).symlink_to(victim)
    with pytest.raises(CLIError, match="INCOMPLETE' is a symbolic link; refusing"):
        OutputDir(out, "test")
    assert victim.read_text() == "precious"
    # planted after the check, between the work and the moves: O_NOFOLLOW refuses it
    (out / MARKER).unlink()
    with pytest.raises(CLIError), OutputDir(out, "test") as o:  # noqa: PT012
        (o.stage / "a").write_text("a")
        (out / MARKER).symlink_to(victim)
    assert victim.read_text() == "precious"
    assert sorted(p.name for p in out.iterdir()) == [MARKER]  # the link only; no stage


def test_a_marker_left_by_a_hard_kill_is_replaced(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text("left by SIGKILL")
    with OutputDir(out, "test") as o:
        (o.stage / "a").write_text("a")
    assert sorted(p.name for p in out.iterdir()) == ["a"]


def test_a_folder_in_use_by_a_running_command_is_refused_naming_it(tmp_path):
    import os

    out = tmp_path / "out"
    out.mkdir()
    (out / output.LOCK).write_text(f"{os.getppid()} tune\n")  # a live process
    with pytest.raises(CLIError, match=rf"in use by cobot-design tune \(process {os.getppid()}\)"):
        with OutputDir(out, "simulate") as o:
            (o.stage / "a").write_text("a")
    assert sorted(p.name for p in out.iterdir()) == [output.LOCK]  # nothing written


def test_a_lock_left_by_a_dead_process_is_taken_over_and_released(tmp_path):
    import subprocess
    import sys

    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    out = tmp_path / "out"
    out.mkdir()
    (out / output.LOCK).write_text(f"{dead.stdout.strip()} tune\n")
    with OutputDir(out, "simulate") as o:
        assert (out / output.LOCK).read_text().split()[1] == "simulate"
        (o.stage / "a").write_text("a")
    assert sorted(p.name for p in out.iterdir()) == ["a"]  # released


def test_the_lock_is_reentrant_in_one_process_and_removes_a_folder_it_made(tmp_path):
    out = tmp_path / "new"
    with output.output_lock(out, "tune"):
        with OutputDir(out, "tune") as o:
            (o.stage / "a").write_text("a")
        assert (out / output.LOCK).is_file()  # still the outer holder's
    assert sorted(p.name for p in out.iterdir()) == ["a"]
    with output.output_lock(tmp_path / "empty", "tune"):
        pass
    assert not (tmp_path / "empty").exists()  # made here and left empty: removed


def test_a_staging_folder_left_by_a_hard_kill_is_removed_by_the_next_command(tmp_path):
    """A SIGKILL between the staging and the moves left INCOMPLETE-tune-* for good
    (benchmarks/soak_tune.py, 1 of 50 trials)."""
    out = tmp_path / "out"
    stale = out / "INCOMPLETE-tune-abc123"
    stale.mkdir(parents=True)
    (stale / "gains.json").write_text("{}")
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "keep").write_text("x")
    (out / "INCOMPLETE-tune-link").symlink_to(victim, target_is_directory=True)
    (out / "INCOMPLETE-notes.txt").write_text("a user's file")
    with OutputDir(out, "tune") as o:
        (o.stage / "gains.json").write_text("new")
    names = sorted(p.name for p in out.iterdir())
    assert names == ["INCOMPLETE-notes.txt", "INCOMPLETE-tune-link", "gains.json"]
    assert (victim / "keep").read_text() == "x"  # never through a link


def test_a_full_disk_while_staging_names_the_file_and_keeps_the_previous_outputs(tmp_path):
    """RLIMIT_FSIZE in the soak: 'cobot-design tune: error: File too large', no file."""
    import errno

    from cobot_design._io import atomic_write

    out = tmp_path / "out"
    out.mkdir()
    (out / "gains.json").write_text("previous")

    def full(fh):
        raise OSError(errno.EFBIG, "File too large")  # what write() raises: no file name

    with pytest.raises(CLIError) as info:
        with OutputDir(out, "tune") as o:
            (o.stage / "history.json").write_text("new")
            atomic_write(o.stage / "gains.json", full)
    msg = str(info.value)
    assert f"cannot write {str(out / 'gains.json')!r}: File too large" in msg
    assert "keeps its previous outputs" in msg and "INCOMPLETE" not in msg
    assert sorted(p.name for p in out.iterdir()) == ["gains.json"]
    assert (out / "gains.json").read_text() == "previous"


def test_a_destination_no_move_can_fill_is_refused_before_the_first_move(tmp_path):
    # OUT/b a folder: os.replace failed at b after a had moved, leaving the marker and a
    # mix of two runs (benchmarks/attack_inputs.py); OUT/sub a link: x moved through it
    out = tmp_path / "out"
    out.mkdir()
    for name in ("a", "b"):
        (out / name).write_text("old")
    (out / "b").unlink()
    (out / "b").mkdir()
    with pytest.raises(CLIError, match=r"cannot write '.*out/b': it is a folder; the folder"):
        with OutputDir(out, "test") as o:
            for name in ("a", "b"):
                (o.stage / name).write_text("new")
    assert (out / "a").read_text() == "old"
    assert sorted(p.name for p in out.iterdir()) == ["a", "b"]  # no marker, no stage
    victim = tmp_path / "victim"
    victim.mkdir()
    (out / "sub").symlink_to(victim)
    with pytest.raises(CLIError, match=r"'.*out/sub' is a symbolic link or a file"):
        with OutputDir(out, "test") as o:
            (o.stage / "a").write_text("new")
            (o.stage / "sub").mkdir()
            (o.stage / "sub" / "x").write_text("new")
    assert list(victim.iterdir()) == [] and (out / "a").read_text() == "old"


def test_a_fifo_planted_as_the_lock_is_taken_over_not_read(tmp_path):
    # reading it (to find the holder's process id) blocked forever
    import os

    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / output.LOCK)
    with output.output_lock(out, "test"):
        assert (out / output.LOCK).read_text().split() == [str(os.getpid()), "test"]
    assert list(out.iterdir()) == []


def test_a_folder_as_the_marker_is_refused_before_the_work(tmp_path):
    # it was found only after the work, when the marker could not be created
    (tmp_path / "out" / MARKER).mkdir(parents=True)
    with pytest.raises(CLIError, match=r"INCOMPLETE' is a folder \(remove it\)"):
        OutputDir(tmp_path / "out", "test")


def test_a_signal_after_the_work_but_before_the_moves_removes_the_stage(tmp_path, monkeypatch):
    # SIGTERM as the last staged file appeared left the staging folder behind (the
    # attack's "tune SIGTERM when sensitivity.png appears": exit 143, INCOMPLETE-tune-*)
    def interrupted():  # the signal lands just before the moves hold signals
        raise KeyboardInterrupt

    monkeypatch.setattr(output, "_signals_held", interrupted)
    out = tmp_path / "out"
    out.mkdir()
    (out / "a").write_text("old")
    with pytest.raises(KeyboardInterrupt), OutputDir(out, "test") as o:
        (o.stage / "a").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == ["a"]
    assert (out / "a").read_text() == "old"


def test_an_empty_out_is_refused_not_taken_for_the_current_folder(tmp_path, monkeypatch):
    # Path("") is ".": derive, export-c and tune --out '' wrote into the current folder
    monkeypatch.chdir(tmp_path)
    with pytest.raises(CLIError, match="^--out must not be empty$"):
        OutputDir("", "test")
    with pytest.raises(CLIError, match="^--out must not be empty$"), output.output_lock("", "t"):
        pass
    assert list(tmp_path.iterdir()) == []


def test_a_folder_planted_as_the_lock_is_refused_naming_it(tmp_path):
    (tmp_path / "out" / output.LOCK).mkdir(parents=True)
    with pytest.raises(CLIError, match=r"cobot-design.lock' is a folder \(remove it\)"):
        with output.output_lock(tmp_path / "out", "test"):
            pass
