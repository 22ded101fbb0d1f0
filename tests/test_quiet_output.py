"""robosuite's INFO and WARNING log lines (no private macro file, robosuite_models and the mink IK not
installed, the controller file at every env build) stay out of our output; its errors do not."""

import logging
import subprocess
import sys

import pytest

pytest.importorskip("robosuite")

from raps.suites.robosuite import ROBOSUITE_LOGGER, quiet_robosuite  # noqa: E402

BUILD = """
import raps
for robot in ("Panda", "XArm7"):
    raps.make("robosuite-lift", obs="state", robot=robot)
env = raps.make("robosuite-door", obs="state", control="raw")
env.reset(seed=1)
env.step(env.action_space.sample())
print("built")
"""


def test_importing_robosuite_and_building_its_envs_prints_no_robosuite_lines():
    # A fresh interpreter: the first `import robosuite` prints most of them.
    out = subprocess.run(
        [sys.executable, "-c", BUILD], capture_output=True, text=True, timeout=300, check=True
    )
    text = out.stdout + out.stderr
    assert "built" in out.stdout
    assert "[robosuite" not in text and "No private macro file" not in text, text


def test_errors_pass_and_the_logger_is_left_as_robosuite_set_it(caplog):
    import robosuite  # noqa: F401 (its logger, as robosuite sets it up)

    logger = logging.getLogger(ROBOSUITE_LOGGER)
    level, filters = logger.level, list(logger.filters)
    with caplog.at_level(logging.INFO, logger=ROBOSUITE_LOGGER):
        with quiet_robosuite(), quiet_robosuite():  # nested: the inner block keeps the outer's filter
            logger.info("info")
        with quiet_robosuite():
            logger.warning("warning")
            logger.error("error")
        logger.warning("after")
    assert [r.getMessage() for r in caplog.records] == ["error", "after"]
    assert (logger.level, logger.filters) == (level, filters)
