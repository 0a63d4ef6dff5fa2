#include <gtest/gtest.h>
#include "octomesh/qef.h"
TEST(Qef, Placeholder) { octomesh::Qef q; EXPECT_TRUE(q.empty()); }
