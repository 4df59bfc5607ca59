"""demcal.doe"""
