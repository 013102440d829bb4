import json

import pytest
from hypothesis import settings

from sensing.io import nhtsa_dir as _nhtsa_dir

# No wall-clock deadline on any property test: speed is measured in bench/, and on this shared
# 2-core host a first example that compiles a numba kernel, or a host stall, takes hundreds of
# ms (a deadline turned that into a CI failure). A test's own @settings may still set one.
settings.register_profile("acu", deadline=None)
settings.load_profile("acu")


@pytest.fixture(scope="session")
def nhtsa_dir():
    folder = _nhtsa_dir()
    if not (folder / "v10146.EV5").exists():
        pytest.skip(
            f"NHTSA crash-test data not found at {folder} (../shared/data/nhtsa beside the checkout)"
        )
    return folder


@pytest.fixture(scope="module")
def cal():
    """The shipped calibration (a test file may define its own ``cal``)."""
    from sensing.calibration import load_calibration

    return load_calibration()


@pytest.fixture(scope="module")
def lic(cal):
    """The shipped calibration's lateral part in the firmware's integers."""
    from firmware_model.lateral import to_lateral_int_calibration

    return to_lateral_int_calibration(cal)


@pytest.fixture()
def acu_json(capsys):
    """Run ``acu ARGS`` (which must exit 0) and parse what it printed as JSON."""
    from acu.cli import main

    def run(*argv):
        assert main(list(argv)) == 0
        return json.loads(capsys.readouterr().out)

    return run
