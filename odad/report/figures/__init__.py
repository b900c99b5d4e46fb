"""The reproducible figures: the registry (:mod:`.registry`) and its entries, one module per
family (:mod:`.mag`, :mod:`.multirate`, :mod:`.relnav`, :mod:`.formation`,
:mod:`.chief_first`, :mod:`.relonly`, :mod:`.world`); importing the package registers them all."""

from . import chief_first, formation, mag, multirate, relnav, relonly, world  # noqa: F401  (each registers its figures)
from .registry import FIGURES, Band, CampaignSpec, Figure, FigureReport, campaigns_of, run_campaigns

__all__ = ["FIGURES", "Band", "CampaignSpec", "Figure", "FigureReport", "campaigns_of", "run_campaigns"]
