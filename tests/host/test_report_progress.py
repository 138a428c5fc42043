"""The progress lines of ``host ingest`` on stderr (host.report.terminal)."""

from host.report.terminal import progress_printer, recon_progress


def test_reconstruction_progress_names_the_files_not_a_python_list(capsys):
    recon_progress(["a.txt"])("reconstructed 3/4 flights")
    recon_progress(["a.txt", "b.txt"])("flight 2 of 9")
    recon_progress("c.txt")("done")
    err = capsys.readouterr().err.splitlines()
    assert err == ["ingest: a.txt: reconstructed 3/4 flights",
                   "ingest: a.txt, b.txt: flight 2 of 9",
                   "ingest: c.txt: done"]


def test_progress_only_for_large_cards(tmp_path):
    small = tmp_path / "small.txt"
    small.write_text("x\n")
    assert progress_printer(str(small)) is None
    assert progress_printer([str(small), str(tmp_path / "missing.txt")]) is None
