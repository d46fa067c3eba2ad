#include <doctest/doctest.h>

#include "formation/flight_plan.hpp"
