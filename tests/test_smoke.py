"""The installed packages import and the console script answers."""

import subprocess
import sys


def test_cli_version() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "sim_validate.cli.main", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0
    assert "sim-validate" in out.stdout


def test_every_exported_name_resolves() -> None:
    """Each package's __all__ lists each name once, and each resolves (the lazy packages
    import it from the module their map names, which raises if the map is wrong)."""
    import analytic
    import mjcf
    import sim_validate

    for module in (analytic, mjcf, sim_validate):
        assert len(set(module.__all__)) == len(module.__all__), module.__name__
        missing = [n for n in module.__all__ if not hasattr(module, n)]
        assert missing == [], (module.__name__, missing)
    assert set(mjcf._LAZY) == set(mjcf.__all__)
