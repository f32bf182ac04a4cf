"""The teaching loop: rounds, teachers, methods as configurations, demonstrations."""
