int main() { return 1; }  // replaced by the foundation work
