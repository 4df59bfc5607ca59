"""demcal.study"""
