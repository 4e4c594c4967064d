"""Input and output shared by every stage: typed errors, TOML fields, atomic writes, progress,
package data and user folders. Owns no numerics.
"""
