"""demcal.virtual"""
