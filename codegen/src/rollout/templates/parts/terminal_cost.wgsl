var lt: array<f32, 1>;
${terminal}(x, p, r, &lt);
j = j + lt[0];
