"""Error budget: station errors with all imperfection sources, each alone, all but each, none."""

from twin.budget.evaluate import StationErrors, station_errors
from twin.budget.run import BudgetRow, budget_cases, run_budget

__all__ = ["BudgetRow", "StationErrors", "budget_cases", "run_budget", "station_errors"]
