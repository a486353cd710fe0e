#include "varcal/fusion/pose_fusion.h"
