"""demcal.imaging"""
