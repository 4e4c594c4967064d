"""Rendering: tables, figures and pages made from saved or returned results; no numerics."""
