"""Every figure the product draws (matplotlib, Agg): maps, assessments, the reproduction."""
