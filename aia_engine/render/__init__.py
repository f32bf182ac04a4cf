"""How reports are drawn: one module per format (markdown, html, svg, csv), the figures built on
svg's axes (charts), and the two reports laid out with them: a session's export (session) and a
sweep's report (sweep). What the numbers are is worked out elsewhere (aia_engine.data.export,
aia_engine.bench.sweep.report); nothing here reads files or imports torch or pybullet.
"""
