"""The sweep report, one module per part: grids, headline, figures, tables, the page."""
