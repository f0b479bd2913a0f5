"""Analyses: small verbs over tidy run tables (MODEL.md section 8)."""
