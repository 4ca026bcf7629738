"""Reports made from a recording folder: the dive report (:mod:`.dive_report`)."""
