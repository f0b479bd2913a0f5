"""Analyses: small verbs over tidy run tables (docs/model.md section 11)."""
