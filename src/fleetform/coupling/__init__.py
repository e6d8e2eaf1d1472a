"""Mutual coupling of a fleet over a weighted graph (thesis Section 4.2.2, docs/thesis-errata.md "Findings")."""
