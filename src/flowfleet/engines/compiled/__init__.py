"""engines/compiled"""
