"""From extracted streams to stiffness and damping: the whole of ``impact identify``.

:func:`identify_log` runs the stages of docs/identify.md in order, each in its own module:

1. align streams (:mod:`~impact.identify.align`): the method (:mod:`~impact.identify.methods`:
   pose, joints or torques, one kinematics strategy each), the clock, cleaning, the time base;
2. the wrench's frame (:mod:`~impact.identify.frame_choice`): the readings to fit;
3. per fit (:mod:`~impact.identify.one_fit`): detect contacts (:mod:`~impact.identify.contacts`),
   project on the normal (:mod:`~impact.identify.projection`), refine onsets
   (:mod:`~impact.identify.onsets`), fit (:mod:`~impact.identify.material_fit`);
4. the force's delay (:mod:`~impact.identify.delay_scan`);
5. what the fit as a whole says (:mod:`~impact.identify.diagnosis`).

Notes and warnings are collected in one :class:`~impact.identify.messages.Diagnostics`.
"""
from __future__ import annotations

from collections.abc import Callable

from impact.identify.align import prepare_streams, slerp_quaternions
from impact.identify.delay_scan import delay_search_wanted, settle_delay
from impact.identify.diagnosis import add_final_findings
from impact.identify.frame_choice import fit_frames, frame_readings
from impact.identify.options import IdentifyOptions
from impact.identify.result import Dataset, IdentifyResult
from impact.identify.streams import LogData
from impact.robot import RobotModel

__all__ = ["Dataset", "IdentifyOptions", "IdentifyResult", "identify_log", "slerp_quaternions"]


def identify_log(log: LogData, robot_factory: Callable[[], RobotModel] | None, opt: IdentifyOptions = IdentifyOptions()
                 ) -> IdentifyResult:
    """Identify ``k`` and ``d`` from one data set. FitError/LogError say precisely why not."""
    streams = prepare_streams(log, robot_factory, opt)  # inputs, method, time base
    streams, readings = frame_readings(streams, opt)  # frames
    search = delay_search_wanted(streams, opt)
    result = fit_frames(streams, opt, readings, log.topics, final=not search)  # contacts, fit
    result = settle_delay(streams, opt, result, log.topics, search)  # time base: the force's delay
    del streams  # no fit follows
    result.scan = None  # nor a delay scan (a skipped search keeps its first fit): its data's memory back
    add_final_findings(result, opt)  # planning with a material that is not Kelvin-Voigt
    return result
