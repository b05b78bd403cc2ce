"""Tests for rwsteer."""
