"""The Textual teaching app. Imports only aia_engine.protocol and light helpers, never
torch or pybullet, so it starts fast and stays responsive."""
