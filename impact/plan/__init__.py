"""Planning the maximum robot-safe pre-impact velocity (paper Secs. III-IV).

Joint limits are mapped to the contact direction (velocity bounds, eq. 10;
acceleration/force polygon, eqs. 12-13) and the penetration MPC of eq. 15 is
solved: an LP maximising the pre-impact velocity, then a QP in its null space.
"""
from impact.plan.binding import Binding
from impact.plan.planner import PlanOptions, Planner
from impact.plan.polygon import Polygon
from impact.plan.result import PlanResult, PlanStatus, Trajectory
from impact.plan.robust import plan_impact, plan_robust

__all__ = ["Binding", "PlanOptions", "PlanResult", "PlanStatus", "Planner", "Polygon", "Trajectory", "plan_impact",
           "plan_robust"]
