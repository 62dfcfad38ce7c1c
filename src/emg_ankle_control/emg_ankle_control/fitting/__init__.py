"""Fitting the model to a subject (paper, section II.E): the eq. 13 objective over one or more
trials and a seeded global search within Table I's bounds."""
