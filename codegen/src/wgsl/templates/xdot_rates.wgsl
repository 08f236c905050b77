for (var i = 0u; i < ${na}u; i = i + 1u) {
    (*xd)[${offset}u + i] = rates[i];
}
